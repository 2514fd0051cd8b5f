//! Zero-order hold (to be written).
