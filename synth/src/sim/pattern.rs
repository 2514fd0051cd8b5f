//! What a real run's master did at each step, for the simulator to reproduce (issues 17, 18):
//! the deadlines at which it ticked and the command delay the slave's application showed.
//!
//! A networked run on a host that pauses its processes skips deadlines (the ticker keeps its
//! grid) and sees a loop delay that varies. Fed this pattern, [`super::simulate_observed`]
//! runs the same closed loop under the same timing: at a skipped step the master's actuator
//! holds its force and no command is sent (the slave holds the last one); with catch-up the
//! controller steps on the held inputs, as `master-site run` does. The comparison with the
//! networked run then measures the software, not the host.

use crate::error::{Result, SynthError};

/// The observed timing of a run, one entry per control period from the first engaged tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TickPattern {
    /// Per step: the master ticked at this deadline (false: the host held it past it).
    pub ran: Vec<bool>,
    /// Per step: the master→slave delay, in samples, of the command the slave applied during
    /// this period.
    pub cmd_delay_samples: Vec<usize>,
    /// Per step: the age, in samples, of the slave measurement the master used at this tick.
    pub meas_delay_samples: Vec<usize>,
    /// At a skipped step the controller steps on its last inputs (the master's catch-up).
    pub catch_up: bool,
}

impl TickPattern {
    /// Checks that both lists cover `steps` steps and that the first step ran.
    pub fn validate(&self, steps: usize) -> Result<()> {
        let covered = [
            self.ran.len(),
            self.cmd_delay_samples.len(),
            self.meas_delay_samples.len(),
        ];
        if covered.iter().any(|n| *n < steps) {
            return Err(SynthError::InvalidArgument(format!(
                "the tick pattern covers {covered:?} (ran, command delay, measurement delay) \
                 entries, the scenario {steps} steps"
            )));
        }
        if steps > 0 && !self.ran[0] {
            return Err(SynthError::InvalidArgument(
                "the tick pattern's first step did not run: it starts at the first tick".into(),
            ));
        }
        Ok(())
    }

    /// Whether the master ticked at step `k` (true beyond the pattern).
    pub(crate) fn ran(&self, k: usize) -> bool {
        self.ran.get(k).copied().unwrap_or(true)
    }

    /// The command and measurement delays at step `k`, if the pattern covers it.
    pub(crate) fn delays(&self, k: usize) -> Option<(usize, usize)> {
        Some((
            *self.cmd_delay_samples.get(k)?,
            *self.meas_delay_samples.get(k)?,
        ))
    }
}
