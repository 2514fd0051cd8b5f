//! Tustin (to be written).
