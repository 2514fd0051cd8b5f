//! A scenario: what the operator does, what the slave touches, for how long, and the devices.
//!
//! TOML, shared by `teleop-synth simulate` and the sites (`slave-site` reads the environment,
//! `master-site` the operator). Device parameters default to the assumed values of
//! `reference/paper/table.json` (the paper's copy lost them). Example:
//!
//! ```toml
//! duration_s = 4.0
//! [operator]
//! mode = "impedance"            # hand impedance pulled toward `reference`, or "force"
//! stiffness_n_per_m = 200.0
//! damping_n_s_per_m = 8.0
//! reference = [[0.0, 0.0], [1.0, 0.01], [2.0, 0.03], [4.0, 0.03]]   # (t_s, x_m) waypoints
//! [environment]
//! kind = "wall"                 # or "free"
//! position_m = 0.002            # slave coordinate of the wall surface
//! stiffness_n_per_m = 3000.0
//! damping_n_s_per_m = 2.0
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Result, SynthError};

/// A device with its local PD loop: `m ẍ + b ẋ + k x = f`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Device {
    /// Mass in kg.
    pub mass_kg: f64,
    /// Damping (physical plus local D gain) in N·s/m.
    pub damping_n_s_per_m: f64,
    /// Stiffness of the local P loop in N/m.
    pub stiffness_n_per_m: f64,
}

impl Device {
    /// The assumed master of `reference/paper/table.json`.
    pub const PAPER_MASTER: Device = Device {
        mass_kg: 0.8,
        damping_n_s_per_m: 33.6,
        stiffness_n_per_m: 720.0,
    };
    /// The assumed slave of `reference/paper/table.json`.
    pub const PAPER_SLAVE: Device = Device {
        mass_kg: 0.2,
        damping_n_s_per_m: 8.4,
        stiffness_n_per_m: 180.0,
    };

    fn validate(&self, field: &str) -> Result<()> {
        positive(&format!("{field}.mass_kg"), self.mass_kg)?;
        non_negative(
            &format!("{field}.damping_n_s_per_m"),
            self.damping_n_s_per_m,
        )?;
        non_negative(
            &format!("{field}.stiffness_n_per_m"),
            self.stiffness_n_per_m,
        )
    }
}

/// What the operator does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum Operator {
    /// A hand impedance `f_h = K (x_ref − x_m) + B (ẋ_ref − ẋ_m)` following piecewise-linear
    /// waypoints `(t_s, x_m)`; in the paper's terms `f_h = f_ha − H x_m` with `H` the spring.
    Impedance {
        /// Hand stiffness K in N/m.
        stiffness_n_per_m: f64,
        /// Hand damping B in N·s/m.
        damping_n_s_per_m: f64,
        /// Waypoints `[t_s, x_m]`, times increasing; held after the last.
        reference: Vec<[f64; 2]>,
    },
    /// A scripted hand force: piecewise-linear waypoints `(t_s, f_h)`.
    Force {
        /// Waypoints `[t_s, f_n]`, times increasing; held after the last.
        force: Vec<[f64; 2]>,
    },
}

/// What the slave touches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Environment {
    /// Nothing: `f_e = 0`.
    Free,
    /// A unilateral wall at `x_s = position_m`: beyond it `f_e = −(k δ + b δ̇)`, never pulling.
    Wall {
        /// Surface position in m (slave coordinates).
        position_m: f64,
        /// Wall stiffness in N/m.
        stiffness_n_per_m: f64,
        /// Wall damping in N·s/m.
        #[serde(default)]
        damping_n_s_per_m: f64,
    },
}

fn default_master() -> Device {
    Device::PAPER_MASTER
}
fn default_slave() -> Device {
    Device::PAPER_SLAVE
}

/// A whole scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Length of the run in seconds.
    pub duration_s: f64,
    /// The operator at the master.
    pub operator: Operator,
    /// The environment at the slave.
    pub environment: Environment,
    /// The master device (defaults to the paper's assumed master).
    #[serde(default = "default_master")]
    pub master: Device,
    /// The slave device (defaults to the paper's assumed slave).
    #[serde(default = "default_slave")]
    pub slave: Device,
    /// Saturation of both actuators in N (none when absent).
    #[serde(default)]
    pub force_limit_n: Option<f64>,
}

fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SynthError::Parse(format!(
            "scenario: {field} must be finite and > 0, got {v}"
        )))
    }
}

fn non_negative(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SynthError::Parse(format!(
            "scenario: {field} must be finite and ≥ 0, got {v}"
        )))
    }
}

fn waypoints(field: &str, pts: &[[f64; 2]]) -> Result<()> {
    if pts.is_empty() {
        return Err(SynthError::Parse(format!(
            "scenario: {field} needs at least one [t_s, value] point"
        )));
    }
    for (i, p) in pts.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(SynthError::Parse(format!(
                "scenario: {field}[{i}] is not finite"
            )));
        }
        if i > 0 && p[0] <= pts[i - 1][0] {
            return Err(SynthError::Parse(format!(
                "scenario: {field}[{i}]: times must increase ({} after {})",
                p[0],
                pts[i - 1][0]
            )));
        }
    }
    Ok(())
}

impl Scenario {
    /// Parse and validate TOML; errors name the field.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let s: Scenario =
            toml::from_str(text).map_err(|e| SynthError::Parse(format!("scenario: {e}")))?;
        s.validate()?;
        Ok(s)
    }

    /// Check every field.
    pub fn validate(&self) -> Result<()> {
        positive("duration_s", self.duration_s)?;
        self.master.validate("master")?;
        self.slave.validate("slave")?;
        if let Some(f) = self.force_limit_n {
            positive("force_limit_n", f)?;
        }
        match &self.operator {
            Operator::Impedance {
                stiffness_n_per_m,
                damping_n_s_per_m,
                reference,
            } => {
                positive("operator.stiffness_n_per_m", *stiffness_n_per_m)?;
                non_negative("operator.damping_n_s_per_m", *damping_n_s_per_m)?;
                waypoints("operator.reference", reference)?;
            }
            Operator::Force { force } => waypoints("operator.force", force)?,
        }
        if let Environment::Wall {
            position_m,
            stiffness_n_per_m,
            damping_n_s_per_m,
        } = &self.environment
        {
            if !position_m.is_finite() {
                return Err(SynthError::Parse(
                    "scenario: environment.position_m is not finite".into(),
                ));
            }
            positive("environment.stiffness_n_per_m", *stiffness_n_per_m)?;
            non_negative("environment.damping_n_s_per_m", *damping_n_s_per_m)?;
        }
        Ok(())
    }

    /// The built-in scenario of the demo: free motion for 2 s, then a push into a stiff wall
    /// (3000 N/m, 0.2 mm from the slave's rest: the κ designs move the slave a few tenths of a mm).
    pub fn free_then_wall() -> Self {
        Self {
            duration_s: 5.0,
            operator: Operator::Impedance {
                stiffness_n_per_m: 200.0,
                damping_n_s_per_m: 8.0,
                reference: vec![
                    [0.0, 0.0],
                    [0.5, 0.01],
                    [1.0, -0.01],
                    [1.5, 0.0],
                    [2.5, 0.04],
                    [4.0, 0.04],
                    [5.0, 0.0],
                ],
            },
            environment: Environment::Wall {
                position_m: 0.0002,
                stiffness_n_per_m: 3000.0,
                damping_n_s_per_m: 2.0,
            },
            master: Device::PAPER_MASTER,
            slave: Device::PAPER_SLAVE,
            force_limit_n: Some(50.0),
        }
    }
}

/// Piecewise-linear interpolation of waypoints, and the slope there; held beyond the ends.
pub fn interpolate(pts: &[[f64; 2]], t: f64) -> (f64, f64) {
    let Some(first) = pts.first() else {
        return (0.0, 0.0);
    };
    if t <= first[0] {
        return (first[1], 0.0);
    }
    for w in pts.windows(2) {
        let ([t0, v0], [t1, v1]) = (w[0], w[1]);
        if t < t1 {
            let slope = (v1 - v0) / (t1 - t0);
            return (v0 + slope * (t - t0), slope);
        }
    }
    (pts[pts.len() - 1][1], 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_example_and_rejects_bad_fields() {
        let ok = r#"
            duration_s = 4.0
            [operator]
            mode = "impedance"
            stiffness_n_per_m = 200.0
            damping_n_s_per_m = 8.0
            reference = [[0.0, 0.0], [1.0, 0.01]]
            [environment]
            kind = "wall"
            position_m = 0.002
            stiffness_n_per_m = 3000.0
        "#;
        let s = Scenario::from_toml_str(ok).unwrap();
        assert_eq!(s.master, Device::PAPER_MASTER);
        let bad = ok.replace("stiffness_n_per_m = 3000.0", "stiffness_n_per_m = -1.0");
        let e = Scenario::from_toml_str(&bad).unwrap_err().to_string();
        assert!(e.contains("environment.stiffness_n_per_m"), "{e}");
        let bad = ok.replace("[1.0, 0.01]", "[0.0, 0.01]");
        assert!(Scenario::from_toml_str(&bad)
            .unwrap_err()
            .to_string()
            .contains("operator.reference[1]"));
        let bad = ok.replace("duration_s", "durations");
        assert!(Scenario::from_toml_str(&bad)
            .unwrap_err()
            .to_string()
            .contains("durations"));
        Scenario::free_then_wall().validate().unwrap();
    }

    #[test]
    fn interpolation_holds_ends_and_gives_slopes() {
        let pts = [[0.0, 0.0], [1.0, 2.0]];
        assert_eq!(interpolate(&pts, -1.0), (0.0, 0.0));
        assert_eq!(interpolate(&pts, 0.5), (1.0, 2.0));
        assert_eq!(interpolate(&pts, 2.0), (2.0, 0.0));
    }
}
