//! The design example of Yan & Salcudean (1996), Section III, as presets κ₁ … κ₅: the plant of
//! eq. (20) with the paper's weights, scalings (`n_p = 10`, `n_f = 40`) and noise/disturbance
//! levels, positions only, no delay, β iterated on the first two outputs.
//!
//! | preset   | change from κ₁                                            | paper's value |
//! |----------|-----------------------------------------------------------|---------------|
//! | `kappa1` | —                                                         | 0.320         |
//! | `kappa2` | W1 four times larger                                      | 0.082         |
//! | `kappa3` | no disturbances, W3 and W4 halved                         | 2.4           |
//! | `kappa4` | disturbances ten times larger                             | 0.25          |
//! | `kappa5` | environment spring E = 10 N/m in the plant                | 0.402         |
//! | `soft1`  | floating devices: both local PD loops at 3 rad/s, ζ = 0.7  | —             |
//! | `paper1` … `paper5` | κ₁ … κ₅ on the devices identified from the paper's results | as κ₁ … κ₅ |
//!
//! `soft1` is not one of the paper's designs: it is κ₁ on devices closer to the paper's maglev
//! flotors (rigid bodies in free space, eq. 4, held only by a weak local PD loop), under which
//! the delay-free design goes unstable with delay and in contact (README, "Soft devices").
//! **The device parameters are ASSUMED.** The paper's copy lost the masses and PD gains; the
//! presets use `reference/paper/table.json` (`params`): master `0.8 kg, 33.6 N·s/m, 720 N/m`,
//! slave `0.2 kg, 8.4 N·s/m, 180 N/m` (mass ratio 4 so that `n_f = n_m n_p`, both PD loops at
//! 30 rad/s with damping ratio 0.7).
//!
//! `paper1` … `paper5` are κ₁ … κ₅ on device parameters *identified* from the paper's published
//! results (its β, contact stability and force scaling) by `synth/examples/fit_paper.rs`: the
//! set that reproduces most of Section III together (README, "Results beside the paper").
//!
//! Each preset is a TOML file under `synth/presets/`, compiled in with `include_str!`, so the
//! presets are also the documentation of the configuration format (`kappa1.toml` is annotated).

/// The presets: name and TOML text.
const PRESETS: [(&str, &str); 11] = [
    ("kappa1", include_str!("../../presets/kappa1.toml")),
    ("kappa2", include_str!("../../presets/kappa2.toml")),
    ("kappa3", include_str!("../../presets/kappa3.toml")),
    ("kappa4", include_str!("../../presets/kappa4.toml")),
    ("kappa5", include_str!("../../presets/kappa5.toml")),
    ("soft1", include_str!("../../presets/soft1.toml")),
    ("paper1", include_str!("../../presets/paper1.toml")),
    ("paper2", include_str!("../../presets/paper2.toml")),
    ("paper3", include_str!("../../presets/paper3.toml")),
    ("paper4", include_str!("../../presets/paper4.toml")),
    ("paper5", include_str!("../../presets/paper5.toml")),
];

/// Names of the built-in presets, in order (`kappa1` … `kappa5`, `soft1`, `paper1` … `paper5`).
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(name, _)| *name).collect()
}

/// The TOML text of preset `name`, or `None` if there is no such preset.
pub fn preset_toml(name: &str) -> Option<&'static str> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}
