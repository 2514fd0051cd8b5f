//! The master's tick core on its own: a tick allocates nothing (counted by the allocator), and
//! a run through every kind of input the core takes — fresh and aging slave states, skipped
//! deadlines it catches up over, the operator's enable released and pressed again, a stop —
//! recorded as the loop records it and replayed through a fresh core, is reproduced bit for
//! bit; one input changed is not.

// Test helpers fail by panicking, with the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

testkit::counting_allocator!();
use testkit::counting_alloc;

use counting_alloc::allocations;
use master_site::controller::{self, ControllerKind, PdGains};
use master_site::device::MasterSample;
use master_site::divergence::DivergenceConfig;
use master_site::io::Received;
use master_site::master_loop::master_state;
use master_site::safety::SafetyConfig;
use master_site::tick::{CoreConfig, MasterCore, TickInput};
use teleop_protocol::{
    Axes, FaultCode, MasterMode, SessionName, SlaveCommand, SlaveMode, SlaveState,
};
use teleop_site::device_map::DeviceMap;
use teleop_site::device_port::DeviceCondition;
use teleop_synth::sim::Scenario;
use teleop_tools::replay;
use teleop_tools::report::{Logged, MasterData};

const MS: u64 = 1_000_000;

fn config() -> CoreConfig {
    CoreConfig {
        ts_s: 1e-3,
        safety: SafetyConfig {
            stale_ns: 50 * MS,
            fade_ns: 100 * MS,
            rearm_ticks: 20,
            engage_timeout_ns: 500 * MS,
        },
        force_limit_n: 50.0,
        rate_limit_n_per_s: 50_000.0,
        divergence: DivergenceConfig::default(),
        catch_up: true,
    }
}

fn core() -> MasterCore {
    core_of(ControllerKind::Pd)
}

fn core_of(kind: ControllerKind) -> MasterCore {
    let (bank, _) = controller::build(
        kind,
        None,
        &Scenario::free_then_wall(),
        1,
        1e-3,
        PdGains::default(),
    )
    .unwrap();
    MasterCore::new(config(), bank).unwrap()
}

fn slave_state(seq: u64, x_s: f64, mode: SlaveMode) -> SlaveState {
    let a = |v: f64| Axes::from_slice(&[v]).unwrap();
    SlaveState {
        energy: teleop_protocol::PortEnergy::default(),
        session: SessionName::new("core").unwrap(),
        seq,
        slave_time_ns: seq * MS,
        applied_cmd_seq: seq.saturating_sub(2),
        x_s: a(x_s),
        v_s: a(0.0),
        f_e: a(0.1 * x_s),
        f_sa_applied: a(0.0),
        mode,
        fault: FaultCode::None,
    }
}

/// What the test's world gives the core at tick `k`: the hand pushes, the slave follows a
/// tenth as far (n_p = 10) a few ticks late and reports Engaged once engaged; the host skips
/// three deadlines every 97 ticks; the operator releases the enable from tick 900 to 1000;
/// the slave's states stop coming for 80 ms from tick 1300; the loop stops at tick 1800.
struct World {
    engaged: bool,
}

impl World {
    fn input<'a>(&self, k: u64, sample: &'a [MasterSample]) -> TickInput<'a> {
        let now_ns = k * MS;
        let silent = (1300..1380).contains(&k);
        let from = if silent { 1300 } else { k };
        let mode = if self.engaged {
            SlaveMode::Engaged
        } else {
            SlaveMode::Idle
        };
        TickInput {
            now_ns,
            skipped: u64::from(k.is_multiple_of(97)) * 3,
            samples: sample,
            device: if (900..1000).contains(&k) {
                DeviceCondition::NotEnabled
            } else {
                DeviceCondition::Ready
            },
            received: (k > 5).then(|| Received {
                state: slave_state(from, 0.1 * sample[0].x_m, mode),
                recv_ns: from * MS - MS / 2,
            }),
            peer_alive: true,
            stopping: k >= 1800,
        }
    }
}

fn sample(k: u64) -> [MasterSample; 1] {
    let t = k as f64 * 1e-3;
    [MasterSample {
        x_m: 0.01 * (3.0 * t).sin(),
        v_m: 0.03 * (3.0 * t).cos(),
        f_h: 1.0 + 0.5 * (5.0 * t).sin(),
    }]
}

/// Runs the world through `core` and records the ticks and commands as the loop does.
fn run(core: &mut MasterCore) -> MasterData {
    let session = SessionName::new("core").unwrap();
    let mut world = World { engaged: false };
    let mut m = MasterData::default();
    for k in 1..=2000u64 {
        let s = sample(k);
        let input = world.input(k, &s);
        let out = core.tick(&input).unwrap();
        world.engaged = out.mode == MasterMode::Engaged || out.mode == MasterMode::Fading;
        let state = master_state(session, k, &input, &out, &out.f_ma[..1]).unwrap();
        m.ticks.push(Logged {
            log_ns: k * MS,
            msg: state,
        });
        let cmd = SlaveCommand {
            passivity: out.passivity,
            energy: out.energy,
            session,
            seq: k,
            send_time_ns: k * MS,
            mode: out.command,
            f_sa: Axes::from_slice(&out.f_sa[..1]).unwrap(),
        };
        m.commands.push(Logged {
            log_ns: k * MS,
            msg: cmd,
        });
    }
    m
}

#[test]
fn a_tick_allocates_nothing() {
    for kind in [ControllerKind::Pd, ControllerKind::Tdpa] {
        let mut core = core_of(kind);
        let world = World { engaged: false };
        for k in 1..=50 {
            let s = sample(k);
            core.tick(&world.input(k, &s)).unwrap();
        }
        let s = sample(97);
        let (n, out) = allocations(|| core.tick(&world.input(97, &s)));
        out.unwrap();
        assert_eq!(n, 0, "{kind:?}: allocations in one tick (with a catch-up)");
    }
}

#[test]
fn a_run_with_every_kind_of_input_replays_bit_for_bit() {
    let mut first = core();
    let m = run(&mut first);
    let counts = first.counts();
    let sup = first.supervisor();
    // The world exercised what it was meant to.
    assert!(counts.catch_up_steps >= 30, "{counts:?}");
    assert!(
        sup.engagements() >= 2,
        "engaged, released, re-engaged: {}",
        sup.engagements()
    );
    assert!(
        sup.releases() >= 1 && sup.faults() >= 1,
        "a release and a stale-state fault"
    );
    assert!(m.ticks.iter().any(|t| t.msg.mode == MasterMode::Fading));
    assert_eq!(
        m.ticks.last().unwrap().msg.mode,
        MasterMode::Safe,
        "stopped"
    );

    let replayed = replay::replay(&m, core(), &DeviceMap::identity(1)).unwrap();
    let c = replay::compare(&replayed);
    assert!(c.exact(), "{c:?}");
    assert_eq!((c.ticks, c.commands), (2000, 2000));

    // One recorded input changed: the replay differs from that tick on.
    let mut changed = m.clone();
    let t = &mut changed.ticks[1200].msg;
    t.x_m = Axes::from_slice(&[t.x_m.as_slice()[0] + 1e-3]).unwrap();
    let seq = t.seq;
    let replayed = replay::replay(&changed, core(), &DeviceMap::identity(1)).unwrap();
    let c = replay::compare(&replayed);
    assert!(!c.exact());
    let first = c.first_difference.unwrap();
    assert!(first.contains(&format!(" {seq}:")), "{first}");
}

/// A run where the slave lags the master by 30 ticks and its port has put in 1e-16 J a tick
/// so far (the master's energies are in slave-equivalent units, 1/(n_f·n_p) = 1/400 of its
/// own: the PD here puts out 3.5e-12 J in 3 s): after each tick, the master port's output and
/// the slave port's input as received.
fn lagging_run(core: &mut MasterCore) -> Vec<(f64, f64)> {
    let mut engaged = false;
    let mut out_in = Vec::new();
    for k in 1..=3000u64 {
        let s = sample(k);
        let mode = if engaged {
            SlaveMode::Engaged
        } else {
            SlaveMode::Idle
        };
        let mut state = slave_state(k, 0.1 * sample(k.saturating_sub(30))[0].x_m, mode);
        state.energy.in_j = 1e-16 * k as f64;
        let input = TickInput {
            now_ns: k * MS,
            skipped: 0,
            samples: &s,
            device: DeviceCondition::Ready,
            received: Some(Received {
                state,
                recv_ns: k * MS - MS / 2,
            }),
            peer_alive: true,
            stopping: false,
        };
        let out = core.tick(&input).unwrap();
        engaged = out.mode == MasterMode::Engaged;
        out_in.push((out.energy.out_j, state.energy.in_j));
    }
    out_in
}

/// TDPA at the master (issue 14): the port's passivity controller keeps what the port puts
/// out within what the slave's port has put in, tick by tick, and says so in the command; the
/// plain PD on the same inputs puts out more (so the check can fail).
#[test]
fn the_masters_passivity_controller_holds_its_output_to_the_slaves_input() {
    let mut tdpa = core_of(ControllerKind::Tdpa);
    let held = lagging_run(&mut tdpa);
    for (k, (out, remote_in)) in held.iter().enumerate() {
        let rounding = 1e-12 * remote_in;
        assert!(
            *out <= remote_in + rounding,
            "tick {}: out {out} J > in {remote_in} J",
            k + 1
        );
    }
    let mut pd = core_of(ControllerKind::Pd);
    let free = lagging_run(&mut pd);
    let over = free
        .iter()
        .filter(|(out, remote_in)| out > remote_in)
        .count();
    assert!(
        over > 100,
        "the PD put out no more than the slave put in ({over} ticks)"
    );
    let s = sample(1);
    let input = TickInput {
        now_ns: 3001 * MS,
        skipped: 0,
        samples: &s,
        device: DeviceCondition::Ready,
        received: None,
        peer_alive: true,
        stopping: false,
    };
    let out = tdpa.tick(&input).unwrap();
    assert_eq!(out.passivity, teleop_protocol::Passivity::Control);
    assert!(out.energy.dissipated_j > 0.0, "{:?}", out.energy);
    assert_eq!(
        pd.tick(&input).unwrap().passivity,
        teleop_protocol::Passivity::Observe
    );
}
