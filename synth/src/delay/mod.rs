//! Models of the network delay e^{-sT}.

pub mod pade;
