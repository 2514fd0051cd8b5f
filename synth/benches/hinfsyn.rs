//! Benchmarks of H∞ synthesis: `hinfsyn` on the κ₁ plant (order 12, 2 measurements,
//! 2 controls) and `beta_opt` on each κ preset, plants read from `reference/paper` at start.
//! Run: `cargo bench -p teleop-synth --bench hinfsyn`.

// Bench code: a missing fixture should stop the bench loudly.
#![allow(clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::DMatrix;
use serde_json::Value;
use teleop_synth::hinf::{beta_opt, hinfsyn, BetaOptions, HinfOptions};
use teleop_synth::Ss;

fn reference_dir() -> PathBuf {
    std::env::var("TELEOP_REFERENCE_DIR").map_or_else(
        |_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/reference"),
        PathBuf::from,
    )
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows = v.as_array().expect("rows");
    let c = rows.first().map_or(0, |r| r.as_array().expect("row").len());
    DMatrix::from_fn(rows.len(), c, |i, j| rows[i][j].as_f64().expect("number"))
}

fn kappa(k: usize) -> Ss {
    let path = reference_dir().join(format!("paper/kappa{k}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let fx: Value = serde_json::from_str(&text).expect("json");
    let p = &fx["plant"];
    Ss::new(
        matrix(&p["a"]),
        matrix(&p["b"]),
        matrix(&p["c"]),
        matrix(&p["d"]),
    )
    .expect("plant")
}

fn bench(c: &mut Criterion) {
    let k1 = kappa(1);
    let opts = HinfOptions::default();
    c.bench_function("hinfsyn kappa1 (n=12, rel_tol 1e-6)", |b| {
        b.iter(|| hinfsyn(&k1, 2, 2, &opts).expect("hinfsyn"))
    });
    let bopts = BetaOptions::default();
    for k in 1..=5 {
        let p = kappa(k);
        c.bench_function(&format!("beta_opt kappa{k} (phi = z1, z2)"), |b| {
            b.iter(|| beta_opt(&p, 2, 2, &[0, 1], &bopts).expect("beta_opt"))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
