//! Square-root balanced truncation (to be written).
