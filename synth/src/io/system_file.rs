//! system file (to be written).
