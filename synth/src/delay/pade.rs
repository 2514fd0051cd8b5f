//! Padé approximants of e^{-sT} (to be written).
