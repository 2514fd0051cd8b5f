//! Controller step of an order-12 controller with 2 inputs and 2 outputs (the order of the
//! kappa1 design), as the loop runs it: `StateSpaceController::step` alone, and through the
//! master's `ControllerBank` (signal layout mapping included), and the master's whole tick core
//! around it (`MasterCore::tick`: supervisor, limits, divergence detector). Target: ≤ 1 µs.
//!
//! `cargo bench -p master-site --bench controller_step`

#![allow(clippy::expect_used)]

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use master_site::controller::ControllerBank;
use master_site::device::MasterSample;
use master_site::divergence::DivergenceConfig;
use master_site::io::Received;
use master_site::safety::SafetyConfig;
use master_site::tick::{CoreConfig, MasterCore, TickInput};
use nalgebra::DMatrix;
use teleop_protocol::controller_file::{ControllerFile, Provenance, StateSpaceMatrices};
use teleop_protocol::{Axes, FaultCode, MasterMode, SessionName, SlaveMode, SlaveState};
use teleop_site::device_port::DeviceCondition;
use teleop_synth::control::{Controller, StateSpaceController};
use teleop_synth::DSs;

const ORDER: usize = 12;

/// A stable, dense discrete system: A = 0.9·Q with Q orthogonal-ish from a fixed LCG (the
/// values do not matter for timing; stability keeps the state bounded over millions of steps).
fn system() -> DSs {
    let mut seed = 12345u64;
    let mut next = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let raw = DMatrix::from_fn(ORDER, ORDER, |_, _| next());
    let norm = raw.norm();
    let a = raw * (0.9 / norm);
    let b = DMatrix::from_fn(ORDER, 2, |_, _| next());
    let c = DMatrix::from_fn(2, ORDER, |_, _| next());
    let d = DMatrix::from_fn(2, 2, |_, _| next());
    DSs::new_discrete(a, b, c, d, 1e-3).expect("valid system")
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

fn bench(c: &mut Criterion) {
    let sys = system();
    let mut k = StateSpaceController::new("order 12", sys.clone());
    let (y, mut u) = ([1e-3, 2e-4], [0.0; 2]);
    c.bench_function("StateSpaceController::step (order 12, 2x2)", |bch| {
        bch.iter(|| {
            k.step(black_box(&y), &mut u).expect("step");
            black_box(u);
        })
    });

    let m = StateSpaceMatrices {
        a: rows(sys.a()),
        b: rows(sys.b()),
        c: rows(sys.c()),
        d: rows(sys.d()),
    };
    let mut file = ControllerFile {
        format_version: 1,
        content_hash: String::new(),
        ts_s: 1e-3,
        gamma: 1.0,
        beta: 0.3,
        design_delay_s: 0.0,
        pade_order: 0,
        n_p: 10.0,
        n_f: 40.0,
        axes: 1,
        inputs: vec!["x_m".into(), "x_s".into()],
        outputs: vec!["f_ma".into(), "f_sa".into()],
        provenance: Provenance {
            source: "config:bench".into(),
            tool_version: "bench".into(),
            created_unix_s: 0,
        },
        continuous: m.clone(),
        discrete: m,
    };
    file.seal().expect("seal");
    let scenario = teleop_synth::sim::Scenario::free_then_wall();
    let (mut bank, _) = master_site::controller::build(
        master_site::controller::ControllerKind::Hinf,
        Some(&file),
        &scenario,
        1,
        1e-3,
        master_site::controller::PdGains::default(),
    )
    .expect("bank");
    let sample = master_site::device::MasterSample {
        x_m: 1e-3,
        v_m: 0.0,
        f_h: 0.1,
    };
    c.bench_function(
        "ControllerBank::step (order 12, one axis, with layout)",
        |bch| bch.iter(|| black_box(bank.step(0, black_box(&sample), 2e-4, 0.0).expect("step"))),
    );
    bench_core(c, bank, sample);
}

/// A slave state as the core receives it, in `mode`, received at `recv_ns`.
fn received(mode: SlaveMode, recv_ns: u64) -> Received {
    let a = |v: f64| Axes::from_slice(&[v]).expect("axes");
    Received {
        state: SlaveState {
            energy: teleop_protocol::PortEnergy::default(),
            session: SessionName::new("bench").expect("name"),
            seq: recv_ns / 1_000_000,
            slave_time_ns: recv_ns,
            applied_cmd_seq: 1,
            x_s: a(2e-4),
            v_s: a(0.0),
            f_e: a(0.0),
            f_sa_applied: a(0.0),
            mode,
            fault: FaultCode::None,
        },
        recv_ns,
    }
}

/// The whole tick core around that bank, engaged: supervisor, controller, both limiters and
/// the divergence detector — what a tick of the loop costs besides its I/O.
fn bench_core(c: &mut Criterion, bank: ControllerBank, sample: MasterSample) {
    let config = CoreConfig {
        ts_s: 1e-3,
        safety: SafetyConfig {
            stale_ns: 50_000_000,
            fade_ns: 100_000_000,
            rearm_ticks: 20,
            engage_timeout_ns: 500_000_000,
        },
        force_limit_n: 50.0,
        rate_limit_n_per_s: 50_000.0,
        divergence: DivergenceConfig::default(),
        catch_up: true,
    };
    let mut core = MasterCore::new(config, bank).expect("core");
    let samples = [sample];
    // The states are made once: only the times move, so the bench times the core alone.
    let (idle, engaged) = (
        received(SlaveMode::Idle, 0),
        received(SlaveMode::Engaged, 0),
    );
    let input = |now_ns: u64, mode| TickInput {
        now_ns,
        skipped: 0,
        samples: &samples,
        device: DeviceCondition::Ready,
        received: Some(Received {
            recv_ns: now_ns - 500_000,
            ..if mode == SlaveMode::Idle {
                idle
            } else {
                engaged
            }
        }),
        peer_alive: true,
        stopping: false,
    };
    let mut now_ns = 1_000_000;
    while core.supervisor().mode() != MasterMode::Engaged {
        core.tick(&input(now_ns, SlaveMode::Idle)).expect("tick");
        now_ns += 1_000_000;
    }
    c.bench_function("MasterCore::tick (order 12, one axis, engaged)", |bch| {
        bch.iter(|| {
            now_ns += 1_000_000;
            black_box(
                core.tick(black_box(&input(now_ns, SlaveMode::Engaged)))
                    .expect("tick"),
            )
        })
    });
    assert_eq!(
        core.supervisor().mode(),
        MasterMode::Engaged,
        "stayed engaged"
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
