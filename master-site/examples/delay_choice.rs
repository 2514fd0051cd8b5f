//! Which preset the demo designs for a delay: kappa1 or kappa5 (E = 10 N/m in the plant),
//! each with the one-way delay in the plant through a Padé approximant of order 2, compared
//! offline with `teleop_synth::sim::simulate` on the demo's scenario with that delay each way
//! (and on stiffer walls): β, γ, divergence, tracking and force scale.
//!
//! `cargo run --release -p master-site --example delay_choice [DELAY_MS…]`

#![allow(clippy::unwrap_used, clippy::expect_used)]

use master_site::design_source::{design_now, DesignRequest};
use teleop_synth::control::StateSpaceController;
use teleop_synth::sim::{simulate, Environment, SignalLayout, SimSetup};

fn main() {
    let delays: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let delays = if delays.is_empty() {
        vec![5.0, 20.0, 50.0]
    } else {
        delays
    };
    for delay_ms in delays {
        for preset in ["kappa1", "kappa5"] {
            let req = DesignRequest {
                preset: preset.into(),
                ts_s: 1e-3,
                delay_s: delay_ms * 1e-3,
                pade_order: 2,
                delay_variation_s: 0.0,
                back_off: None,
            };
            let file = match design_now(&req) {
                Ok(f) => f,
                Err(e) => {
                    println!("{preset} at {delay_ms} ms: design failed: {e:#}");
                    continue;
                }
            };
            let (sys, _) = master_site::controller::discrete_system(&file, 1e-3).unwrap();
            let layout = SignalLayout::from_names(&file.inputs, &file.outputs).unwrap();
            for wall_n_per_m in [3000.0, 30_000.0] {
                let mut sc = master_site::scenarios::scenario("free-then-wall").unwrap();
                sc.duration_s = 6.0;
                if let Environment::Wall {
                    stiffness_n_per_m, ..
                } = &mut sc.environment
                {
                    *stiffness_n_per_m = wall_n_per_m;
                }
                let setup = SimSetup::with_delay(1e-3, delay_ms * 1e-3, layout.clone()).unwrap();
                let mut k = StateSpaceController::new(preset, sys.clone());
                let tr = simulate(&setup, &sc, &mut k).unwrap();
                println!(
                    "{preset} delay {delay_ms} ms wall {wall_n_per_m} N/m: beta {:.4} gamma {:.4} order {} diverged {:?} \
                     tracking rms {:.3} mm force scale {:?} peak |f_ma| {:.2} N",
                    file.beta,
                    file.gamma,
                    file.discrete.nstates(),
                    tr.diverged_at_s,
                    tr.position_tracking_rms_m(file.n_p) * 1e3,
                    tr.force_scale_achieved(0.002),
                    tr.f_ma_n.iter().fold(0.0f64, |a, v| a.max(v.abs())),
                );
            }
        }
    }
}
