//! Identifying Section III's lost device parameters from the paper's published results (issue
//! 13 §1): a reproducible search (fixed seed) over the master's and slave's mass, local-loop
//! natural frequency ω and damping ratio ζ (k = m·ω², b = 2·ζ·ω·m), each κ preset's weights,
//! scalings and environment kept, minimizing
//!
//! J = Σ_κ ln²(β_κ / β_κ^paper)                     (β of κ₁…κ₅: 0.320, 0.082, 2.4, 0.25, 0.402)
//!   + ln²(E₁ / 50 N/m)                             (κ₁ loses stability against a ~50 N/m spring)
//!   + max(0, ln(3000 / E₅))²                        (κ₅ stable beyond 3000 N/m)
//!   + max(0, ln(20 / s₁))²                          (κ₁'s force scaling "roughly more than 20×")
//!   + [κ₃ stable unheld]                            (κ₃ oscillates when neither device is held)
//!
//! where E_κ is the first spring stiffness at which the continuous closed loop (no delay) of
//! κ's design is unstable (10⁴ N/m when none up to there), s₁ κ₁'s static force scaling
//! |f_ma|/|f_e| with a 10 N/m spring (as `teleop-synth analyze` reports it), and "unheld" the
//! loop with a zero hand impedance in free space, its controller Tustin-discretized at the
//! paper's experimental 5 ms (the oscillation was seen in an experiment). Every claim's
//! residual is printed for the best set, the runner-up and the presets' own devices (stiff κ,
//! soft1 and the identified paper1 … paper5), so that no claim is bought silently with another.
//!
//! Two searches: free, and with n_m = m_m/m_s = n_f/n_p (= 4, the paper's n_f = n_m·n_p). Each:
//! `SAMPLES` log-uniform samples (default 80), then `NM_ITERATIONS` of Nelder–Mead from the best two.
//!
//! `cargo run --release -p teleop-synth --example fit_paper [-- SAMPLES]` (`-- 0`: only the
//! claims of the stiff, soft1 and identified `paper1`…`paper5` devices).

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use teleop_synth::analysis::paper_claims::{
    claims, PAPER_BETA, PAPER_E1_N_PER_M, PAPER_E5_AT_LEAST, PAPER_SCALING_AT_LEAST,
};
use teleop_synth::plant::{Device, PlantConfig};

const SEED: u64 = 19_960_501;
/// Nelder–Mead iterations from each of the two best samples.
const NM_ITERATIONS: usize = 150;

/// The unknowns, in log space: ln m_m, ln m_s, ln ω_m, ln ζ_m, ln ω_s, ln ζ_s.
type Point = [f64; 6];
const LOWER: Point = [-3.0, -4.0, -0.7, -3.0, -0.7, -3.0]; // 0.05 kg, 0.018 kg, 0.5 rad/s, ζ 0.05
const UPPER: Point = [1.6, 0.7, 4.1, 0.7, 4.1, 0.7]; // 5 kg, 2 kg, 60 rad/s, ζ 2

fn devices(p: &Point) -> (Device, Device) {
    let dev = |m: f64, w: f64, z: f64| Device {
        mass_kg: m.exp(),
        stiffness_n_per_m: m.exp() * (2.0 * w).exp(),
        damping_n_s_per_m: 2.0 * z.exp() * w.exp() * m.exp(),
    };
    (dev(p[0], p[2], p[3]), dev(p[1], p[4], p[5]))
}

/// The point searched: with `tied`, the master's mass is not free but n_f/n_p = 4 times the
/// slave's (the paper's n_f = n_m·n_p).
fn untied(p: &Point, tied: bool) -> Point {
    let mut q = *p;
    if tied {
        q[0] = q[1] + (40.0f64 / 10.0).ln();
    }
    q
}

/// J of a point (a failed design or analysis costs 1e3: infeasible there).
fn cost(p: &Point, tied: bool) -> f64 {
    let q = untied(p, tied);
    if q.iter()
        .zip(LOWER.iter().zip(UPPER))
        .any(|(x, (l, u))| *x < *l || *x > u)
    {
        return 1e3;
    }
    claims(Some(devices(&q))).map_or(1e3, |c| c.objective())
}

/// Nelder–Mead (Lagarias et al. 1998's standard coefficients) for `iters` iterations.
fn nelder_mead(start: Point, tied: bool, iters: usize) -> (Point, f64) {
    let mut simplex: Vec<(Point, f64)> = (0..=6)
        .map(|i| {
            let mut p = start;
            if i > 0 {
                p[i - 1] += 0.3;
            }
            (p, cost(&p, tied))
        })
        .collect();
    for _ in 0..iters {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let worst = simplex[6];
        let mut centroid = [0.0; 6];
        for (p, _) in &simplex[..6] {
            for (c, x) in centroid.iter_mut().zip(p) {
                *c += x / 6.0;
            }
        }
        let along = |t: f64| -> Point {
            std::array::from_fn(|j| centroid[j] + t * (worst.0[j] - centroid[j]))
        };
        let r = along(-1.0);
        let fr = cost(&r, tied);
        if fr < simplex[0].1 {
            let e = along(-2.0);
            let fe = cost(&e, tied);
            simplex[6] = if fe < fr { (e, fe) } else { (r, fr) };
        } else if fr < simplex[5].1 {
            simplex[6] = (r, fr);
        } else {
            let c = along(0.5);
            let fc = cost(&c, tied);
            if fc < worst.1 {
                simplex[6] = (c, fc);
            } else {
                let best = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    s.0 = std::array::from_fn(|j| best[j] + 0.5 * (s.0[j] - best[j]));
                    s.1 = cost(&s.0, tied);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex[0]
}

fn describe(p: &Point, tied: bool) -> String {
    let q = untied(p, tied);
    let (m, s) = devices(&q);
    format!(
        "master m {:.3} kg, k {:.2} N/m, b {:.2} N·s/m (ω {:.2} rad/s, ζ {:.2}); slave m {:.3} kg, \
         k {:.2} N/m, b {:.2} N·s/m (ω {:.2} rad/s, ζ {:.2})",
        m.mass_kg,
        m.stiffness_n_per_m,
        m.damping_n_s_per_m,
        q[2].exp(),
        q[3].exp(),
        s.mass_kg,
        s.stiffness_n_per_m,
        s.damping_n_s_per_m,
        q[4].exp(),
        q[5].exp()
    )
}

fn search(samples: usize, tied: bool) -> Result<()> {
    let t0 = std::time::Instant::now();
    let mut rng = rand::rngs::StdRng::seed_from_u64(SEED + u64::from(tied));
    let mut found: Vec<(Point, f64)> = (0..samples)
        .map(|_| {
            let mut p = [0.0; 6];
            for (j, x) in p.iter_mut().enumerate() {
                *x = rng.gen_range(LOWER[j]..UPPER[j]);
            }
            (p, cost(&p, tied))
        })
        .collect();
    found.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut refined: Vec<(Point, f64)> = found[..2]
        .iter()
        .map(|(p, _)| nelder_mead(*p, tied, NM_ITERATIONS))
        .collect();
    refined.sort_by(|a, b| a.1.total_cmp(&b.1));
    let label = if tied { "n_m = n_f/n_p = 4" } else { "free" };
    println!(
        "\n## search: {label} ({samples} samples + 2 × {NM_ITERATIONS} Nelder–Mead iterations, {:.0} s)",
        t0.elapsed().as_secs_f64()
    );
    for (rank, (p, j)) in refined.iter().enumerate() {
        let c = claims(Some(devices(&untied(p, tied))))?;
        println!(
            "{}: J = {j:.3}: {}\n   {}",
            ["best", "runner-up"][rank],
            describe(p, tied),
            c.line()
        );
    }
    let d = |a: &Point, b: &Point| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    println!(
        "distance best ↔ runner-up in log-parameters: {:.2} (0.69 is a factor 2 in one parameter)",
        d(&refined[0].0, &refined[1].0)
    );
    Ok(())
}

fn main() -> Result<()> {
    let samples: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()
        .context("SAMPLES must be a whole number")?
        .unwrap_or(80);
    println!("paper: β {PAPER_BETA:?}, E₁ ≈ {PAPER_E1_N_PER_M} N/m, E₅ > {PAPER_E5_AT_LEAST} N/m, s₁ > {PAPER_SCALING_AT_LEAST}×, κ₃ unheld unstable");
    println!("stiff κ devices: {}", claims(None)?.line());
    let soft = PlantConfig::preset("soft1")?;
    println!(
        "soft1 devices:   {}",
        claims(Some((soft.master, soft.slave)))?.line()
    );
    let paper = PlantConfig::preset("paper1")?;
    println!(
        "paper1…5 presets: {}",
        claims(Some((paper.master, paper.slave)))?.line()
    );
    // `-- 0`: the references only, no search.
    if samples >= 2 {
        search(samples, false)?;
        search(samples, true)?;
    }
    Ok(())
}
