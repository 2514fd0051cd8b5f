//! Which measurement feeds which controller input, and which controller output is which
//! actuator: read from the signal names a controller file carries (`y = [f̃_h, f̃_e, x̃_m, x̃_s]`
//! with the force entries only where force sensing was designed in; `u = [f_ma, f_sa]`).

use crate::error::{Result, SynthError};

/// A measurement the controller reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Measurement {
    /// Master position (local, current).
    MasterPosition,
    /// Slave position (arrives delayed).
    SlavePosition,
    /// Hand force on the master (local, current).
    HandForce,
    /// Environment force on the slave (arrives delayed).
    EnvironmentForce,
}

impl Measurement {
    /// Whether it comes from the slave site, through the return delay.
    pub fn is_remote(self) -> bool {
        matches!(self, Self::SlavePosition | Self::EnvironmentForce)
    }

    fn from_name(name: &str) -> Option<Self> {
        // Accept the bare names and decorated ones such as "x_m_meas" or "f~_h".
        let n: String = name
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        let stem = n.trim_end_matches("_meas").trim_end_matches("_measured");
        match stem {
            "x_m" => Some(Self::MasterPosition),
            "x_s" => Some(Self::SlavePosition),
            "f_h" => Some(Self::HandForce),
            "f_e" => Some(Self::EnvironmentForce),
            _ => None,
        }
    }
}

/// The controller's inputs and outputs in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SignalLayout {
    /// Measurements, in the controller's input order.
    pub inputs: Vec<Measurement>,
    /// Index of `f_ma` among the controller's outputs.
    pub f_ma: usize,
    /// Index of `f_sa` among the controller's outputs.
    pub f_sa: usize,
    /// Number of outputs.
    pub noutputs: usize,
}

impl SignalLayout {
    /// From the names in a controller file; an unknown name is an error naming it.
    pub fn from_names(inputs: &[String], outputs: &[String]) -> Result<Self> {
        let inputs = inputs
            .iter()
            .map(|n| {
                Measurement::from_name(n).ok_or_else(|| {
                    SynthError::Parse(format!(
                        "controller input \"{n}\" is not one of x_m, x_s, f_h, f_e"
                    ))
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let find = |want: &str| {
            outputs.iter().position(|n| n == want).ok_or_else(|| {
                SynthError::Parse(format!("controller outputs {outputs:?} lack \"{want}\""))
            })
        };
        Ok(Self {
            inputs,
            f_ma: find("f_ma")?,
            f_sa: find("f_sa")?,
            noutputs: outputs.len(),
        })
    }

    /// The design example: positions only.
    pub fn positions_only() -> Self {
        Self {
            inputs: vec![Measurement::MasterPosition, Measurement::SlavePosition],
            f_ma: 0,
            f_sa: 1,
            noutputs: 2,
        }
    }
}
