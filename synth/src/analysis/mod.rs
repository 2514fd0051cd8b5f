//! Analysis of a teleoperation controller on the UNWEIGHTED loop of Yan & Salcudean (1996):
//! closed-loop Bode data of the responses to the hand force (Figs. 8, 10, 11 of the paper) and
//! stability against the environment stiffness (Section III, "Hard Contact") and against the
//! one-way network delay (Section II, remark 1; Section IV), each for the continuous loop and
//! for the sampled-data loop at the control period.
//!
//! * [`teleop_loop`]: the loop itself (devices, hand, environment, link delays, controller),
//!   by named-signal interconnection; Padé, exact-frequency and sampled-data variants.
//! * [`nyquist`]: the exact-delay generalized Nyquist test of the continuous loop.
//! * [`round_trip`]: the loop through the network and delay-independent stability.
//! * [`stability`]: verdicts (eigenvalues, Nyquist, sampled eigenvalues) and growth rates.
//! * [`passivity`]: the teleoperator's admittance, its positive-real and scattering tests;
//!   [`passivity_study`]: issue 13 §3, the wave-variable designs against it.
//! * [`bode`]: closed-loop Bode data and the achieved force scaling.
//! * [`sweep`]: grid plus bisection of the first loss of stability;
//!   [`stiffness_sweep`] over E ∈ [0, 10⁴] N/m, [`delay_sweep`] over T ∈ [0, 200] ms.
//! * [`report`]: everything written to a directory (CSV, JSON, PNG, SVG) with a summary.
//! * [`progress`]: progress bars on stderr.
//!
//! ```no_run
//! use teleop_synth::analysis::{closed_loop, Delays, TeleopSystem, layout_from_names};
//! use teleop_synth::plant::PlantConfig;
//! # fn k() -> teleop_synth::Ss { unimplemented!() }
//! let sys = TeleopSystem::from_config(&PlantConfig::preset("kappa1")?)?;
//! let layout = layout_from_names(&["x_m_meas".into(), "x_s_meas".into()], &["f_ma".into(), "f_sa".into()])?;
//! let cl = closed_loop(&sys, &k(), &layout, &Delays::none(), 1)?;
//! # Ok::<(), teleop_synth::SynthError>(())
//! ```

pub mod bode;
pub mod delay_sweep;
pub mod nyquist;
pub mod paper_claims;
pub mod passivity;
pub mod passivity_study;
pub mod progress;
#[cfg(feature = "tools")]
pub mod report;
pub mod round_trip;
pub mod stability;
pub mod stiffness_sweep;
pub mod sweep;
pub mod teleop_loop;

pub use bode::{closed_loop_bode, force_scaling, BodeCurve, BodeData};
pub use delay_sweep::{delay_sweep, DelaySweep, DelaySweepOptions};
pub use nyquist::{NyquistLoop, NyquistVerdict};
pub use progress::Progress;
#[cfg(feature = "tools")]
pub use report::{write_analysis, AnalysisInput, AnalysisOptions, AnalysisSummary};
pub use round_trip::{round_trip_gain, RoundTrip};
pub use stability::{ContinuousChecker, DiscreteChecker, Method, PadeOptions, Verdict};
pub use stiffness_sweep::{stiffness_sweep, StiffnessSweep, StiffnessSweepOptions};
pub use sweep::{Boundary, Sweep, SweepPoint};
pub use teleop_loop::{
    closed_loop, discrete_closed_loop, layout_from_names, sample_delay, Delays, ExactLoop,
    OpenLoop, TeleopSystem, EXOGENOUS, OUTPUTS,
};
