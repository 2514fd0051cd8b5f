//! Where the H∞ controller comes from: a controller file (`--controller FILE`), or a design
//! from a plant preset at start-up (`--preset NAME`, optionally for a one-way delay with a Padé
//! approximant), through `teleop_synth::design::design`. Designs are cached by content: the key
//! hashes the preset's TOML text, the period, the delay and Padé order and the synth version,
//! so a changed preset or option never loads a stale controller.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use teleop_protocol::controller_file::ControllerFile;
use teleop_site::SiteError;
use teleop_synth::design::{design, Design, DesignOptions};
use teleop_synth::plant::{preset_toml, DelayVariation, PlantConfig};

/// What to design.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignRequest {
    /// Plant preset name (`kappa1` … `kappa5`, `soft1`).
    pub preset: String,
    /// Control period, s.
    pub ts_s: f64,
    /// One-way delay designed for, s (0: none).
    pub delay_s: f64,
    /// Padé order of the delay (ignored without delay).
    pub pade_order: usize,
    /// ± range of the delay's variation designed for, s (0: a fixed delay; see
    /// `teleop_synth::plant::delay_variation`).
    pub delay_variation_s: f64,
    /// Fraction of β_opt given up for a controller further from the feasibility edge (None:
    /// the pipeline's default, 2 %). A delay design on soft devices needs more to hold the
    /// exact delay (README, "Soft devices": 50 % at 30 ms).
    pub back_off: Option<f64>,
}

/// Loads a controller file; its errors name the field and are usage errors (exit status 2).
pub fn load(path: &Path) -> Result<ControllerFile> {
    ControllerFile::load(path).map_err(|e| {
        SiteError::config(format!("--controller {}", path.display()), e.to_string()).into()
    })
}

/// The controller file of a design (sealed with its content hash): synth's own conversion, so
/// the demo's files are the ones `teleop-synth design -o` writes.
pub fn controller_file(d: &Design, req: &DesignRequest) -> Result<ControllerFile> {
    Ok(teleop_synth::design::controller_file(
        d,
        &format!("preset:{}", req.preset),
        1,
    )?)
}

/// Designs `req` now (seconds to tens of seconds: the β iteration runs many γ searches).
pub fn design_now(req: &DesignRequest) -> Result<ControllerFile> {
    let config = PlantConfig::preset(&req.preset)
        .map_err(|e| SiteError::config("--preset", e.to_string()))?;
    let opts = DesignOptions {
        ts_s: req.ts_s,
        delay_override: (req.delay_s > 0.0).then_some((req.delay_s, req.pade_order)),
        delay_variation: (req.delay_variation_s > 0.0)
            .then(|| DelayVariation::new(req.delay_variation_s, req.ts_s)),
        ..DesignOptions::default()
    };
    let mut opts = opts;
    if let Some(b) = req.back_off {
        opts.beta.back_off = b;
    }
    let t0 = Instant::now();
    let _ticker = crate::progress::Heartbeat::start(format!("designing {}", req.preset));
    let d = design(&config, &opts)
        .with_context(|| format!("designing the H∞ controller of preset {}", req.preset))?;
    let variation = match d.variation_gain {
        Some(g) => format!(
            ", ±{} ms variation with ‖T_ẑŵ‖∞ = {g:.3}",
            req.delay_variation_s * 1e3
        ),
        None => String::new(),
    };
    eprintln!(
        "master: designed {} (delay {} ms, Padé {}{variation}): β = {:.4}, γ = {:.4}, order {}, in {:.1} s",
        req.preset,
        req.delay_s * 1e3,
        if req.delay_s > 0.0 { req.pade_order } else { 0 },
        d.beta.beta,
        d.gamma,
        d.controller.nstates(),
        t0.elapsed().as_secs_f64()
    );
    controller_file(&d, req)
}

/// The cache key of `req`: hex SHA-256 (first 16 digits) of everything the design depends on.
pub fn cache_key(req: &DesignRequest) -> Result<String> {
    let text = preset_toml(&req.preset).ok_or_else(|| {
        SiteError::config(
            "--preset",
            format!(
                "unknown preset \"{}\" (known: {})",
                req.preset,
                teleop_synth::plant::preset_names().join(", ")
            ),
        )
    })?;
    let mut h = Sha256::new();
    h.update(b"master-site design cache v1\0");
    h.update(text.as_bytes());
    h.update(req.ts_s.to_bits().to_le_bytes());
    h.update(req.delay_s.to_bits().to_le_bytes());
    h.update((req.pade_order as u64).to_le_bytes());
    // Hashed only when designed for, so the keys of fixed-delay designs stay what they were.
    if req.delay_variation_s > 0.0 {
        h.update(b"variation\0");
        h.update(req.delay_variation_s.to_bits().to_le_bytes());
    }
    // Likewise a back-off other than the default's.
    if let Some(b) = req.back_off {
        h.update(b"back-off\0");
        h.update(b.to_bits().to_le_bytes());
    }
    h.update(concat!("teleop-synth ", env!("CARGO_PKG_VERSION")).as_bytes());
    let digest = h.finalize();
    Ok(digest.iter().take(8).map(|b| format!("{b:02x}")).collect())
}

/// The cached file of `req` in `dir`.
pub fn cache_path(dir: &Path, req: &DesignRequest) -> Result<PathBuf> {
    Ok(dir.join(format!(
        "controller-{}-{}.toml",
        req.preset,
        cache_key(req)?
    )))
}

/// The controller of `req`: from `cache_dir` when a file for the same key is there and
/// loads (its content hash checks), else designed now and saved there.
pub fn cached_design(req: &DesignRequest, cache_dir: Option<&Path>) -> Result<ControllerFile> {
    let Some(dir) = cache_dir else {
        return design_now(req);
    };
    let path = cache_path(dir, req)?;
    if path.exists() {
        match ControllerFile::load(&path) {
            Ok(f) => {
                eprintln!("master: using cached controller {}", path.display());
                return Ok(f);
            }
            Err(e) => eprintln!(
                "master: cached controller {} unusable ({e}); designing again",
                path.display()
            ),
        }
    }
    eprintln!(
        "master: designing the controller for preset {} (delay {} ms), once; cached in {}",
        req.preset,
        req.delay_s * 1e3,
        dir.display()
    );
    let file = design_now(req)?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    file.save(&path)
        .with_context(|| format!("saving the controller to {}", path.display()))?;
    Ok(file)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn req(variation_s: f64) -> DesignRequest {
        DesignRequest {
            preset: "kappa5".into(),
            ts_s: 1e-3,
            delay_s: 0.02,
            pade_order: 2,
            delay_variation_s: variation_s,
            back_off: None,
        }
    }

    #[test]
    fn every_design_input_is_in_the_cache_key() {
        let base = cache_key(&req(0.0)).unwrap();
        assert_eq!(base.len(), 16);
        assert_ne!(base, cache_key(&req(0.002)).unwrap());
        assert_ne!(
            cache_key(&req(0.002)).unwrap(),
            cache_key(&req(0.003)).unwrap()
        );
        let mut other = req(0.0);
        other.delay_s = 0.025;
        assert_ne!(base, cache_key(&other).unwrap());
        other = req(0.0);
        other.pade_order = 1;
        assert_ne!(base, cache_key(&other).unwrap());
        other = req(0.0);
        other.preset = "nope".into();
        assert!(cache_key(&other).is_err());
    }
}
