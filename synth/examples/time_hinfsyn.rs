//! Time `hinf::hinfsyn` (or `hinf::beta_opt`) on plant files, for `benches/slycot_compare.sh`.
//!
//! Usage: `time_hinfsyn [--beta] [--reps N] FILE.json...` where each file holds
//! `{"plant": {"a","b","c","d"}, "nmeas"?, "ncon"?}` (row-major matrices; nmeas/ncon default
//! to 2, as in the κ fixtures). Prints one JSON object per file on stdout:
//! `{"file", "n", "gamma" | "beta", "median_s", "min_s", "reps", "iterations"}`.

use std::time::Instant;

use anyhow::{bail, Context, Result};
use nalgebra::DMatrix;
use serde_json::{json, Value};
use teleop_synth::hinf::{beta_opt, hinfsyn, BetaOptions, HinfOptions};
use teleop_synth::Ss;

fn matrix(v: &Value, name: &str) -> Result<DMatrix<f64>> {
    let rows = v
        .as_array()
        .with_context(|| format!("{name} must be an array of rows"))?;
    let ncols = rows.first().and_then(Value::as_array).map_or(0, Vec::len);
    let mut m = DMatrix::zeros(rows.len(), ncols);
    for (i, row) in rows.iter().enumerate() {
        let row = row
            .as_array()
            .with_context(|| format!("{name}[{i}] must be an array"))?;
        if row.len() != ncols {
            bail!("{name}[{i}] has {} entries, expected {ncols}", row.len());
        }
        for (j, x) in row.iter().enumerate() {
            m[(i, j)] = x
                .as_f64()
                .with_context(|| format!("{name}[{i}][{j}] is not a number"))?;
        }
    }
    Ok(m)
}

fn plant(v: &Value) -> Result<Ss> {
    let (a, b, c, d) = (
        matrix(&v["a"], "a")?,
        matrix(&v["b"], "b")?,
        matrix(&v["c"], "c")?,
        matrix(&v["d"], "d")?,
    );
    Ok(Ss::new(a, b, c, d)?)
}

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1).peekable();
    let (mut beta, mut reps, mut files) = (false, 50usize, Vec::new());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--beta" => beta = true,
            "--reps" => reps = args.next().context("--reps needs a number")?.parse()?,
            _ => files.push(a),
        }
    }
    if files.is_empty() {
        bail!("usage: time_hinfsyn [--beta] [--reps N] FILE.json...");
    }
    for file in files {
        let text = std::fs::read_to_string(&file).with_context(|| file.clone())?;
        let fx: Value = serde_json::from_str(&text).with_context(|| file.clone())?;
        let p = plant(&fx["plant"]).with_context(|| format!("{file}: plant"))?;
        let nmeas = fx["nmeas"].as_u64().unwrap_or(2) as usize;
        let ncon = fx["ncon"].as_u64().unwrap_or(2) as usize;
        let mut times = Vec::with_capacity(reps);
        let mut out = json!({"file": file, "n": p.nstates(), "reps": reps});
        for _ in 0..reps.max(1) {
            let t0 = Instant::now();
            if beta {
                let s = beta_opt(&p, nmeas, ncon, &[0, 1], &BetaOptions::default())?;
                times.push(t0.elapsed().as_secs_f64());
                out["beta"] = json!(s.beta);
                out["iterations"] = json!(s.trials.len());
            } else {
                let s = hinfsyn(&p, nmeas, ncon, &HinfOptions::default())?;
                times.push(t0.elapsed().as_secs_f64());
                out["gamma"] = json!(s.gamma);
                out["iterations"] = json!(s.diagnostics.iterations);
            }
        }
        out["min_s"] = json!(times.iter().copied().fold(f64::INFINITY, f64::min));
        out["median_s"] = json!(median(times));
        println!("{out}");
    }
    Ok(())
}
