//! Sustained recorder throughput with zstd, in records per second:
//!
//! 1. the writer alone on one core (`McapRecordWriter`: CDR encoding, MCAP framing, zstd
//!    compression, writes to a file), which bounds what the recorder can sustain;
//! 2. end to end: a producer thread pushing into the queue (retrying when full, so nothing is
//!    dropped) and the writer thread draining it, until `finish` returns.
//!
//! Rates are given per wall-clock second and per CPU-second (thread or process CPU time): on a
//! shared machine the second is the measure of what one core sustains.
//!
//! Records are a 1 kHz master's mix (command, slave state, master state with its slave state)
//! at 6 axes with values that change every tick. Prints the median of 5 runs of 1,000,000.
//!
//! `cargo bench -p teleop-protocol --bench recorder_throughput`

#![allow(clippy::unwrap_used)]

use std::fs::File;
use std::io::BufWriter;
use std::time::Instant;

use teleop_protocol::recorder::{McapRecordWriter, Record};
use teleop_protocol::*;

const RECORDS: u64 = 1_000_000;
const RUNS: usize = 5;

fn axes(k: u64, scale: f64) -> Axes {
    let v: Vec<f64> = (0..6)
        .map(|i| scale * ((k as f64) * 1e-3 + i as f64).sin())
        .collect();
    Axes::from_slice(&v).unwrap()
}

fn record(session: SessionName, i: u64) -> Record {
    let k = i / 3;
    let t = k * 1_000_000;
    let state = SlaveState {
        energy: teleop_protocol::PortEnergy::default(),
        session,
        seq: k,
        slave_time_ns: t + 77,
        applied_cmd_seq: k.saturating_sub(1),
        x_s: axes(k, 0.01),
        v_s: axes(k + 7, 0.1),
        f_e: axes(k + 13, 3.0),
        f_sa_applied: axes(k + 17, 2.0),
        mode: SlaveMode::Engaged,
        fault: FaultCode::None,
    };
    let message = match i % 3 {
        0 => Message::SlaveCommand(SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session,
            seq: k,
            send_time_ns: t,
            mode: CommandMode::Engage,
            f_sa: axes(k, 2.0),
        }),
        1 => Message::SlaveState(state),
        _ => Message::MasterState(MasterState {
            energy: teleop_protocol::PortEnergy::default(),
            session,
            seq: k,
            master_time_ns: t,
            x_m: axes(k + 3, 0.1),
            f_h: axes(k + 5, 1.0),
            f_ma: axes(k + 11, 40.0),
            mode: MasterMode::Engaged,
            slave_state: Some(state),
            slave_state_age_ns: 400_000,
            device: DeviceStatus::Ready,
            device_axis: 0,
            peer_alive: true,
            deadlines_skipped: 0,
            stopping: false,
        }),
    };
    Record {
        log_time_ns: t + i % 3,
        message,
    }
}

/// CPU time this thread has run, s: the machine may be shared, so wall-clock rates understate
/// what one core sustains.
fn thread_cpu_s() -> f64 {
    cpu_time::ThreadTime::now().as_duration().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else to parse.
    let session = SessionName::new("bench").unwrap();
    let dir = std::env::temp_dir().join(format!("teleop-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bench.mcap");
    let records: Vec<Record> = (0..RECORDS).map(|i| record(session, i)).collect();
    let level: u32 = std::env::var("TELEOP_BENCH_ZSTD_LEVEL")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(RecorderConfig::default().compression_level);
    let config = RecorderConfig {
        compression_level: level,
        ..RecorderConfig::default()
    };
    let meta = RecordingMetadata::default();

    let mut direct = Vec::new();
    let mut per_cpu_s = Vec::new();
    let mut size = 0;
    for _ in 0..RUNS {
        let out = BufWriter::new(File::create(&path).unwrap());
        let start = Instant::now();
        let cpu0 = thread_cpu_s();
        let mut w = McapRecordWriter::new(out, &session, &meta, &config).unwrap();
        for r in &records {
            w.write(r).unwrap();
        }
        w.finish(0).unwrap();
        direct.push(RECORDS as f64 / start.elapsed().as_secs_f64());
        per_cpu_s.push(RECORDS as f64 / (thread_cpu_s() - cpu0));
        size = std::fs::metadata(&path).unwrap().len();
    }
    println!(
        "writer alone, one thread, zstd level {level}: median {:.0} records/s wall clock, \
         {:.0} records per CPU-second, over {RUNS} runs of {RECORDS} ({:.1} MB file, {:.1} B/record)",
        median(direct),
        median(per_cpu_s),
        size as f64 / 1e6,
        size as f64 / RECORDS as f64
    );

    let mut threaded = Vec::new();
    let mut threaded_cpu = Vec::new();
    for _ in 0..RUNS {
        let start = Instant::now();
        let cpu0 = cpu_time::ProcessTime::now();
        let rec = Recorder::create(&path, &session, &meta, config.clone()).unwrap();
        for r in &records {
            while !rec.try_push(*r) {
                // Give the core to the writer rather than spin: the machine has two.
                std::thread::yield_now();
            }
        }
        let stats = rec.finish().unwrap();
        assert_eq!((stats.written, stats.dropped), (RECORDS, 0));
        threaded.push(RECORDS as f64 / start.elapsed().as_secs_f64());
        threaded_cpu.push(RECORDS as f64 / cpu0.elapsed().as_secs_f64());
    }
    println!(
        "recorder, producer + writer thread: median {:.0} records/s wall clock, {:.0} records \
         per CPU-second of both threads together, over {RUNS} runs",
        median(threaded),
        median(threaded_cpu)
    );
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("load average during the run: {}", load.trim());
    std::fs::remove_dir_all(dir).unwrap();
}
