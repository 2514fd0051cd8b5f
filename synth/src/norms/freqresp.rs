//! Frequency response and H∞ norm (to be written).
