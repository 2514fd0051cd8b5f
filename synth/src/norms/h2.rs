//! H2 norm (to be written).
