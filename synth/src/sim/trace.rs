//! A simulated run, one row per control period, with CSV output and the metrics the
//! distributed runs also report.

use std::io::Write;

use super::dynamics::TwinState;

/// Columns of a run.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Time in s.
    pub t_s: Vec<f64>,
    /// Operator reference position in m (NaN for a scripted force).
    pub x_ref_m: Vec<f64>,
    /// Master position in m.
    pub x_m_m: Vec<f64>,
    /// Slave position in m.
    pub x_s_m: Vec<f64>,
    /// Hand force on the master in N.
    pub f_h_n: Vec<f64>,
    /// Environment force on the slave in N.
    pub f_e_n: Vec<f64>,
    /// Master actuator force applied, in N.
    pub f_ma_n: Vec<f64>,
    /// Slave actuator force commanded by the controller, in N.
    pub f_sa_cmd_n: Vec<f64>,
    /// Slave actuator force applied (after the command delay and the limit), in N.
    pub f_sa_n: Vec<f64>,
    /// When the run stopped because the loop diverged.
    pub diverged_at_s: Option<f64>,
}

impl Trace {
    /// An empty trace with room for `n` rows.
    pub fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        Self {
            t_s: v(),
            x_ref_m: v(),
            x_m_m: v(),
            x_s_m: v(),
            f_h_n: v(),
            f_e_n: v(),
            f_ma_n: v(),
            f_sa_cmd_n: v(),
            f_sa_n: v(),
            diverged_at_s: None,
        }
    }

    /// Append a row.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        t: f64,
        x_ref: f64,
        s: &TwinState,
        f_h: f64,
        f_e: f64,
        f_ma: f64,
        f_sa_cmd: f64,
        f_sa: f64,
    ) {
        self.t_s.push(t);
        self.x_ref_m.push(x_ref);
        self.x_m_m.push(s.x_m);
        self.x_s_m.push(s.x_s);
        self.f_h_n.push(f_h);
        self.f_e_n.push(f_e);
        self.f_ma_n.push(f_ma);
        self.f_sa_cmd_n.push(f_sa_cmd);
        self.f_sa_n.push(f_sa);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// RMS of the kinematic-correspondence error `x_m − n_p x_s`, in m.
    pub fn position_tracking_rms_m(&self, n_p: f64) -> f64 {
        rms(self.x_m_m.iter().zip(&self.x_s_m).map(|(m, s)| m - n_p * s))
    }

    /// The force scaling achieved (the design asks f_ma = n_f·f_e): Σ f_ma / Σ f_e from the
    /// first sample in contact (|f_e| above `min_contact_n`) to the end — the ratio of the
    /// impulses the operator feels and the environment exerts. `None` when the slave never
    /// touched anything (or the impulse is zero).
    ///
    /// Not a same-instant comparison: f_ma answers f_e one measurement delay later, and under
    /// delay the slave may bounce on the wall, so samples in contact and their answers do not
    /// line up (a least-squares slope of same-instant samples, used before, reported 0.18 for a
    /// design that scales by 14 — the `soft1` design for 30 ms, in the sim at 30 ms). The
    /// impulses from first contact to the end agree whatever the lag, up to what f_e did in the
    /// last lag before the end.
    pub fn force_scale_achieved(&self, min_contact_n: f64) -> Option<f64> {
        let first = self.f_e_n.iter().position(|f| f.abs() > min_contact_n)?;
        let f_e: f64 = self.f_e_n[first..].iter().sum();
        let f_ma: f64 = self.f_ma_n.get(first..)?.iter().sum();
        (f_e != 0.0 && f_e.is_finite() && f_ma.is_finite()).then_some(f_ma / f_e)
    }

    /// Write the trace as CSV with a header row.
    pub fn write_csv(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(
            w,
            "t_s,x_ref_m,x_m_m,x_s_m,f_h_n,f_e_n,f_ma_n,f_sa_cmd_n,f_sa_n"
        )?;
        for i in 0..self.len() {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{}",
                self.t_s[i],
                self.x_ref_m[i],
                self.x_m_m[i],
                self.x_s_m[i],
                self.f_h_n[i],
                self.f_e_n[i],
                self.f_ma_n[i],
                self.f_sa_cmd_n[i],
                self.f_sa_n[i]
            )?;
        }
        Ok(())
    }
}

fn rms(it: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in it {
        sum += v * v;
        n += 1;
    }
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}
