//! The teleoperation generalized plant of Yan & Salcudean (1996), *Teleoperation Controller
//! Design using H∞-Optimization with Application to Motion-Scaling*, Fig. 6, and the presets
//! κ₁ … κ₅ of its design example (Section III).
//!
//! * [`config`]: the TOML description ([`PlantConfig`]) and its validation: devices
//!   `P = 1/(m s² + b s + k)` (Section II, remark 4), scalings `n_p`, `n_f` (eq. 5), impedances
//!   `H`, `E` (eq. 4), force sensing, delays `W_T` (eq. 12), noise and disturbance weights
//!   (`W_in`, eq. 13), error outputs with weights (`W_out`, eq. 13).
//! * [`weights`]: weighting transfer functions.
//! * [`delay_variation`]: the variation of the delay around its nominal value as an
//!   uncertainty, with its weight (issue 18).
//! * [`blocks`]: devices, devices in contact with an impedance, weights, Padé delays.
//! * [`build`](mod@build): the named-signal interconnection giving the plant of eqs. (13)–(17)
//!   (and eq. 20 for the design example), made minimal.
//! * [`presets`]: κ₁ … κ₅ (device parameters ASSUMED, see there).
//!
//! ```no_run
//! use teleop_synth::plant::{self, PlantConfig};
//! let p = plant::build(&PlantConfig::preset("kappa1")?)?;
//! assert_eq!((p.plant.ninputs(), p.plant.noutputs()), (8, 6));
//! # Ok::<(), teleop_synth::SynthError>(())
//! ```

pub mod blocks;
pub mod build;
pub mod config;
pub mod delay_variation;
pub mod presets;
pub mod weights;

pub use build::{build, TeleopPlant, MINREAL_TOL};
pub use config::{
    Delay, DelayConfig, Device, DisturbanceWeights, ErrorKind, ErrorOutput, ExogenousWeights,
    Impedance, NoiseWeights, Passivity, PlantConfig,
};
pub use delay_variation::DelayVariation;
pub use presets::{preset_names, preset_toml};
pub use weights::Weight;
