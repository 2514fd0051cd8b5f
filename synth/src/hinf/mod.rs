//! H∞ output-feedback synthesis and the paper's β iteration (to be written).
