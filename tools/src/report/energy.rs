//! The energy of the network between the devices (the controller and the link), recomputed
//! from the two sites' recordings alone — not from the energies the sites' observers wrote —
//! with the definition of `teleop_site::tdpa`: at each recorded tick the work of the
//! recorded actuator force over the displacement since the tick before, `w = scale · f · Δx`
//! (`scale = 1/(n_f·n_p)` at the master, 1 at the slave), positive into the device. The
//! network's stored energy at time t is what both ports have put in less what they have
//! taken out, each site's sums up to its last tick at or before t:
//!
//! ```text
//! E_net(t) = Σ_master (−w) + Σ_slave (−w)
//! ```
//!
//! A passive network keeps `E_net(t) ≥ 0` at every t (TDPA's guarantee). The sites stamp
//! their ticks with the same host's clock (`teleop_site::clock`: Unix time at start-up plus
//! monotonic time), so on one host the two sums line up in time.

use anyhow::{bail, Result};
use serde::Serialize;

use super::{Logged, MasterData, SlaveData};

/// What the recordings say about the network's energy, J.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct NetworkEnergy {
    /// Lowest `E_net(t)` over the run (≥ 0 for a passive network).
    pub min_net_j: f64,
    /// When it was lowest, s after the first recorded tick of either site.
    pub min_at_s: f64,
    /// `E_net` at the end.
    pub final_net_j: f64,
    /// What the master's port put in, J (slave-equivalent units).
    pub master_in_j: f64,
    /// What it took out.
    pub master_out_j: f64,
    /// What the slave's port put in.
    pub slave_in_j: f64,
    /// What it took out.
    pub slave_out_j: f64,
    /// What the two passivity controllers dissipated, as the sites recorded it.
    pub dissipated_j: f64,
}

/// One port's running net input `Σ(−w)` at each tick: (time, value), and its in/out totals.
struct Port {
    net: Vec<(u64, f64)>,
    in_j: f64,
    out_j: f64,
}

/// `seq` gives a tick's number and how many numbers before it went to deadlines the host made
/// the loop skip (the master numbers its deadlines; the slave its ticks).
fn port<T>(
    site: &str,
    ticks: &[Logged<T>],
    seq: impl Fn(&T) -> (u64, u64),
    stamp: impl Fn(&T) -> u64,
    x_f: impl Fn(&T) -> (&[f64], &[f64]),
    scale: f64,
) -> Result<Port> {
    let mut p = Port {
        net: Vec::with_capacity(ticks.len()),
        in_j: 0.0,
        out_j: 0.0,
    };
    let mut last: Option<(&T, u64)> = None;
    for t in ticks {
        let (s, skipped) = seq(&t.msg);
        if let Some((before, before_seq)) = last {
            if s != before_seq + 1 + skipped {
                bail!(
                    "the {site}'s recording skips from tick {before_seq} to {s}: the energy \
                     needs every tick (was the recorder dropping?)"
                );
            }
            let (x0, _) = x_f(before);
            let (x, f) = x_f(&t.msg);
            let w: f64 = scale
                * f.iter()
                    .zip(x)
                    .zip(x0)
                    .map(|((f, x), x0)| f * (x - x0))
                    .sum::<f64>();
            if w > 0.0 {
                p.out_j += w;
            } else {
                p.in_j -= w;
            }
        }
        p.net.push((stamp(&t.msg), p.in_j - p.out_j));
        last = Some((&t.msg, s));
    }
    Ok(p)
}

/// The network's energy from a run's two recordings (`n_p`, `n_f` are the run's scalings),
/// and `E_net(t)` at every tick of either site (site clock, ns).
pub fn network_energy(
    master: &MasterData,
    slave: &SlaveData,
    n_p: f64,
    n_f: f64,
) -> Result<(NetworkEnergy, Vec<(u64, f64)>)> {
    let m = port(
        "master",
        &master.ticks,
        |s| (s.seq, u64::from(s.deadlines_skipped)),
        |s| s.master_time_ns,
        |s| (s.x_m.as_slice(), s.f_ma.as_slice()),
        1.0 / (n_f * n_p),
    )?;
    let s = port(
        "slave",
        &slave.states,
        |s| (s.seq, 0),
        |s| s.slave_time_ns,
        |s| (s.x_s.as_slice(), s.f_sa_applied.as_slice()),
        1.0,
    )?;
    let (Some(&(m0, _)), Some(&(s0, _))) = (m.net.first(), s.net.first()) else {
        bail!("a recording holds no ticks: no energy to count");
    };
    let t0 = m0.min(s0);
    let series = merge(&m.net, &s.net);
    let (min_at_ns, min_net_j) =
        series
            .iter()
            .copied()
            .fold((0, f64::INFINITY), |lo, p| if p.1 < lo.1 { p } else { lo });
    let final_net_j = series.last().map_or(0.0, |p| p.1);
    let dissipated = master
        .ticks
        .last()
        .map_or(0.0, |t| t.msg.energy.dissipated_j)
        + slave
            .states
            .last()
            .map_or(0.0, |t| t.msg.energy.dissipated_j);
    let summary = NetworkEnergy {
        min_net_j,
        min_at_s: min_at_ns.saturating_sub(t0) as f64 * 1e-9,
        final_net_j,
        master_in_j: m.in_j,
        master_out_j: m.out_j,
        slave_in_j: s.in_j,
        slave_out_j: s.out_j,
        dissipated_j: dissipated,
    };
    Ok((summary, series))
}

/// Both ports' running sums in time order: their total after each tick of either.
fn merge(a: &[(u64, f64)], b: &[(u64, f64)]) -> Vec<(u64, f64)> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    let (mut va, mut vb) = (0.0, 0.0);
    while i < a.len() || j < b.len() {
        let take_a = j >= b.len() || (i < a.len() && a[i].0 <= b[j].0);
        let t = if take_a {
            va = a[i].1;
            i += 1;
            a[i - 1].0
        } else {
            vb = b[j].1;
            j += 1;
            b[j - 1].0
        };
        out.push((t, va + vb));
    }
    out
}
