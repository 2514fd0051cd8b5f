//! From a teleoperator description to a verified, discretized controller: plant (Fig. 6 with
//! Padé delays) → β iteration (eq. 11) → optional balanced reduction → Tustin at Ts. Every step
//! is checked: the delivered (possibly reduced) continuous controller must stabilize the plant,
//! and its scaled closed-loop norm is recomputed, not assumed.

pub mod file;
pub mod pipeline;
pub mod wave;

pub use file::{controller_file, controllers};
pub use pipeline::{design, Design, DesignOptions, DesignTimings};
pub use wave::{wave_design, ChannelNorm, WaveDesign};
