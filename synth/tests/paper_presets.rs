//! The `paper1` … `paper5` presets: κ₁ … κ₅ on the device parameters identified from the
//! paper's published results (`synth/examples/fit_paper.rs`). Checked against the paper's own
//! figures (Section III), claim by claim, with the residuals the identification reported — so a
//! change to the pipeline, the analysis or the presets that moves a claim fails here, and the
//! claim it does not reproduce (κ₄'s β) is pinned as not reproduced.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use teleop_synth::analysis::paper_claims::{claims, E_MAX, PAPER_BETA, PAPER_E1_N_PER_M};
use teleop_synth::design::{design, DesignOptions};
use teleop_synth::plant::PlantConfig;

#[test]
fn the_identified_devices_reproduce_section_iii_but_kappa4() {
    let p = PlantConfig::preset("paper1").unwrap();
    let c = claims(Some((p.master, p.slave))).unwrap();
    eprintln!("paper1…5: {}", c.line());
    // β of κ₁, κ₂, κ₃, κ₅ within 6 % of the paper's (measured: 3.1, 5.4, 0.8, 0.0 %).
    for (i, (b, paper)) in c.beta.iter().zip(PAPER_BETA).enumerate() {
        let rel = (b / paper - 1.0).abs();
        if i == 3 {
            // κ₄: the disturbances ×10 do not bind on these devices either: β stays κ₁'s.
            assert!(
                (b / c.beta[0] - 1.0).abs() < 1e-3,
                "κ₄ {b} against κ₁ {}",
                c.beta[0]
            );
            assert!(rel > 0.2, "κ₄ now near the paper's 0.25: {b}");
        } else {
            assert!(rel < 0.06, "κ{}: β {b} against the paper's {paper}", i + 1);
        }
    }
    // "Hard Contact": κ₁ unstable from about 50 N/m; κ₅ stable beyond 3000 N/m.
    assert!((c.e1 / PAPER_E1_N_PER_M - 1.0).abs() < 0.1, "E₁ = {}", c.e1);
    assert!(c.e5 >= E_MAX, "E₅ = {}", c.e5);
    // "Roughly more than 20×" of n_f = 40.
    assert!(c.scaling1 > 20.0 && c.scaling1 < 40.0, "{}", c.scaling1);
    // κ₃ unstable with neither device held, its controller sampled at the experiments' 5 ms.
    assert!(!c.kappa3_unheld_stable);
    assert!(
        (c.objective() - 0.051).abs() < 0.01,
        "J = {}",
        c.objective()
    );
}

#[test]
fn each_paper_preset_is_its_kappa_on_the_identified_devices() {
    for n in 1..=5 {
        let (paper, kappa) = (
            PlantConfig::preset(&format!("paper{n}")).unwrap(),
            PlantConfig::preset(&format!("kappa{n}")).unwrap(),
        );
        let same = PlantConfig {
            name: paper.name.clone(),
            description: paper.description.clone(),
            master: paper.master.clone(),
            slave: paper.slave.clone(),
            ..kappa
        };
        assert_eq!(paper, same, "paper{n}");
    }
    let d = design(
        &PlantConfig::preset("paper5").unwrap(),
        &DesignOptions::default(),
    )
    .unwrap();
    assert!(
        (d.beta.beta / PAPER_BETA[4] - 1.0).abs() < 0.01,
        "{}",
        d.beta.beta
    );
}
