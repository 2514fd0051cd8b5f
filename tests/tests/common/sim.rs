//! The offline twin of a networked run: `teleop_synth::sim` with the same scenario, the same
//! controller and the loop delay measured from the master's recording.
//!
//! Why one number is enough for the delay: the master's position depends only on the total
//! loop delay D (command plus measurement), since the slave's response reaches the master only
//! through the measurement path; putting all of D on the command path makes the simulator's
//! `x_s` exactly the measurement the master's controller used, which is also what the report's
//! tracking error uses (x_s as the master received it). D is measured per engaged tick: at
//! master tick k the controller used a slave state whose position was integrated under the
//! command s' the slave applied in its previous tick (the previous state's echo), so
//! D = k − 1 − s' (master-site's `tests/sim_agreement.rs` derives the same).

use std::collections::HashMap;

use teleop_protocol::MasterMode;
use teleop_synth::control::{Controller, PositionPd, StateSpaceController};
use teleop_synth::sim::{
    simulate, simulate_observed, Scenario, SignalLayout, SimSetup, TickPattern, Trace,
};

use super::pair::Law;
use super::MasterData;

/// The loop delay of each engaged tick, in samples, and how many ticks had each.
pub fn loop_delays(m: &MasterData) -> HashMap<i64, usize> {
    let echo: HashMap<u64, u64> = m
        .states
        .iter()
        .map(|s| (s.msg.seq, s.msg.applied_cmd_seq))
        .collect();
    let k0 = m
        .ticks
        .iter()
        .find(|t| t.msg.mode == MasterMode::Engaged)
        .map_or(0, |t| t.msg.seq);
    let mut delays: HashMap<i64, usize> = HashMap::new();
    for t in m.ticks.iter().filter(|t| t.msg.mode == MasterMode::Engaged) {
        let Some(state) = t.msg.slave_state else {
            continue;
        };
        let Some(&prev) = echo.get(&(state.seq.saturating_sub(1))) else {
            continue;
        };
        if prev >= k0 {
            *delays
                .entry(t.msg.seq as i64 - 1 - prev as i64)
                .or_default() += 1;
        }
    }
    delays
}

/// The most frequent loop delay, samples.
pub fn dominant_delay(delays: &HashMap<i64, usize>) -> i64 {
    delays
        .iter()
        .max_by_key(|(d, c)| (**c, -**d))
        .map(|(d, _)| *d)
        .expect("no engaged tick with a known loop delay")
}

/// The weighted mean loop delay, samples.
pub fn mean_delay(delays: &HashMap<i64, usize>) -> f64 {
    let n: usize = delays.values().sum();
    delays
        .iter()
        .map(|(d, c)| *d as f64 * *c as f64)
        .sum::<f64>()
        / n as f64
}

/// The demo's free-then-wall scenario for `duration_s`.
pub fn scenario(duration_s: f64) -> Scenario {
    let mut s = master_site::scenarios::scenario("free-then-wall").unwrap();
    s.duration_s = duration_s;
    s
}

/// The controller of `law` and its signal layout, as the master built it at Ts = 1 ms.
pub fn controller(law: &Law) -> (Box<dyn Controller>, SignalLayout) {
    match law {
        Law::Hinf { preset, .. } => {
            let file = law.controller_file().unwrap();
            let (sys, _) = master_site::controller::discrete_system(&file, 1e-3).unwrap();
            let layout = SignalLayout::from_names(&file.inputs, &file.outputs).unwrap();
            (Box::new(StateSpaceController::new(preset, sys)), layout)
        }
        Law::Pd {
            kp_n_per_m,
            kd_n_s_per_m,
        } => {
            let pd = master_site::controller::PdGains::default();
            let k = PositionPd::new(
                *kp_n_per_m,
                *kd_n_s_per_m,
                10.0,
                40.0,
                1e-3,
                pd.cutoff_rad_s,
            )
            .unwrap();
            (Box::new(k), SignalLayout::positions_only())
        }
    }
}

/// Simulates `scenario` with `law` and a loop delay of `d` samples (all on the command path).
pub fn simulate_law(law: &Law, scenario: &Scenario, d: i64) -> Trace {
    let (mut k, layout) = controller(law);
    let setup = SimSetup {
        ts_s: 1e-3,
        delay_cmd_samples: usize::try_from(d.max(0)).unwrap(),
        delay_meas_samples: 0,
        substeps: 4,
        layout,
    };
    simulate(&setup, scenario, k.as_mut()).unwrap()
}

/// Simulates `scenario` with `law` under the timing a run had (`testkit`'s `tick_pattern`):
/// the master's skipped deadlines, the command the slave applied in each period and the age of
/// each measurement. Its `x_s_m` is replaced by the slave position as the master saw it, so the
/// trace's tracking error is the report's (x_s as the master received it).
pub fn simulate_law_observed(law: &Law, scenario: &Scenario, pattern: &TickPattern) -> Trace {
    let (mut k, layout) = controller(law);
    let setup = SimSetup {
        ts_s: 1e-3,
        delay_cmd_samples: 0,
        delay_meas_samples: 0,
        substeps: 4,
        layout,
    };
    let mut tr = simulate_observed(&setup, scenario, k.as_mut(), pattern).unwrap();
    tr.x_s_m = super::x_s_as_seen(&tr, pattern);
    tr
}
