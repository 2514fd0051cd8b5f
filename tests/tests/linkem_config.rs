//! linkem's configuration, CLI merge, control commands and random models, without sockets.

// Test helpers fail the test on error, with a location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::{Duration, Instant};

use clap::Parser;
use rand::rngs::StdRng;
use rand::SeedableRng;
use teleop_tests::linkem::cli::Args;
use teleop_tests::linkem::clock::DEFAULT_SPIN;
use teleop_tests::linkem::control::{Param, Scope};
use teleop_tests::linkem::jitter::{sample_delay, JitterDist};
use teleop_tests::linkem::loss::{GilbertElliott, LossModel};
use teleop_tests::linkem::queue::{ReleaseQueue, Wake};
use teleop_tests::linkem::{Command, Dir, LinkemError, OutageMode, Proto, RawConfig};

const EXAMPLE: &str = include_str!("../src/linkem/example.toml");

#[test]
fn the_example_file_parses_to_what_it_says() {
    let c = RawConfig::from_toml("example.toml", EXAMPLE)
        .unwrap()
        .validate()
        .unwrap();
    assert_eq!(c.listen.proto, Proto::Udp);
    assert_eq!(c.listen.addr.port(), 17447);
    assert_eq!(c.target.addr.port(), 7447);
    assert_eq!(c.control.unwrap().port(), 17500);
    assert_eq!(c.outage_mode, OutageMode::Stall);
    assert_eq!(c.rt_priority, 10);
    assert_eq!(c.spin, Duration::from_micros(50));
    assert_eq!(c.outages.len(), 2);
    assert_eq!(c.outages[1].start, Duration::from_secs(20));
    assert_eq!(c.outages[1].duration, Duration::from_millis(500));
    assert_eq!(c.a_to_b.delay_ms, 20.0);
    assert_eq!(c.a_to_b.jitter, JitterDist::Uniform);
    assert_eq!(c.a_to_b.loss, LossModel::Bernoulli { p: 0.01 });
    assert_eq!(c.a_to_b.duplicate, 0.001);
    let ge = GilbertElliott {
        p_good_to_bad: 0.01,
        p_bad_to_good: 0.25,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    assert_eq!(c.b_to_a.loss, LossModel::gilbert_elliott(ge));
}

fn field_of(text: &str) -> String {
    let base = "listen = \"udp/127.0.0.1:1\"\ntarget = \"udp/127.0.0.1:2\"\n";
    let raw = RawConfig::from_toml("t", &format!("{base}{text}")).unwrap();
    match raw.validate() {
        Err(LinkemError::Config { field, .. }) => field,
        other => panic!("`{text}` gave {other:?}"),
    }
}

#[test]
fn every_bad_value_is_reported_with_its_key() {
    let cases = [
        ("[a_to_b]\ndelay_ms = -1", "a_to_b.delay_ms"),
        ("[b_to_a]\njitter_ms = 1e9", "b_to_a.jitter_ms"),
        ("[b_to_a]\njitter = \"cauchy\"", "b_to_a.jitter"),
        ("[a_to_b]\nloss = 1.01", "a_to_b.loss"),
        ("[a_to_b]\nduplicate = -0.1", "a_to_b.duplicate"),
        (
            "[a_to_b]\ngilbert_elliott = { p_good_to_bad = 0.1, p_bad_to_good = 2 }",
            "a_to_b.gilbert_elliott.p_bad_to_good",
        ),
        (
            "[a_to_b]\nloss = 0.1\ngilbert_elliott = { p_good_to_bad = 0.1, p_bad_to_good = 0.5 }",
            "a_to_b.loss",
        ),
        (
            "outages = [{ start_s = 1, duration_s = 1 }, { start_s = 2, duration_s = 0 }]",
            "outages[1].duration_s",
        ),
        (
            "outages = [{ start_s = -1, duration_s = 1 }]",
            "outages[0].start_s",
        ),
        ("outage_mode = \"pause\"", "outage_mode"),
        ("queue_bytes = 10", "queue_bytes"),
        ("rt_priority = 100", "rt_priority"),
        ("spin_us = 1001", "spin_us"),
        ("spin_us = -1", "spin_us"),
        ("control = \"127.0.0.1\"", "control"),
        ("control = \"udp/127.0.0.1:5\"", "control"),
        ("control = \"192.168.1.1:5\"", "control"),
    ];
    for (text, field) in cases {
        assert_eq!(field_of(text), field, "for `{text}`");
    }
}

#[test]
fn unknown_keys_and_missing_endpoints_are_refused() {
    let err = RawConfig::from_toml("t", "listen = \"udp/127.0.0.1:1\"\nlag_ms = 3").unwrap_err();
    assert!(matches!(err, LinkemError::ConfigFile { .. }), "{err}");
    assert!(err.to_string().contains("lag_ms"), "{err}");
    let raw = RawConfig::from_toml("t", "listen = \"udp/127.0.0.1:1\"").unwrap();
    assert!(raw.validate().unwrap_err().to_string().contains("`target`"));
    let raw = RawConfig::from_toml(
        "t",
        "listen = \"sctp/127.0.0.1:1\"\ntarget = \"udp/127.0.0.1:2\"",
    )
    .unwrap();
    assert!(raw.validate().unwrap_err().to_string().contains("`listen`"));
}

#[test]
fn per_direction_flags_override_the_both_direction_flags_which_override_the_file() {
    let args = Args::try_parse_from([
        "linkem",
        "--listen",
        "udp/127.0.0.1:17447",
        "--target",
        "udp/127.0.0.1:7447",
        "--delay-ms",
        "20",
        "--jitter-ms",
        "5",
        "--loss",
        "0.1",
        "--b-to-a-delay-ms",
        "3",
        "--a-to-b-gilbert-elliott",
        "0.01,0.25",
        "--a-to-b-loss",
        "0",
        "--reorder",
        "--outage",
        "5:2",
        "--outage-mode",
        "reset",
    ])
    .unwrap();
    let c = args.to_config().unwrap();
    assert_eq!((c.a_to_b.delay_ms, c.b_to_a.delay_ms), (20.0, 3.0));
    assert_eq!((c.a_to_b.jitter_ms, c.b_to_a.jitter_ms), (5.0, 5.0));
    assert!(matches!(c.a_to_b.loss, LossModel::GilbertElliott { .. }));
    assert_eq!(c.b_to_a.loss, LossModel::Bernoulli { p: 0.1 });
    assert!(c.a_to_b.reorder && c.b_to_a.reorder);
    assert_eq!(c.outages.len(), 1);
    assert_eq!(c.outages[0].start, Duration::from_secs(5));
    assert_eq!(c.outage_mode, OutageMode::Reset);
}

#[test]
fn control_commands_parse() {
    assert_eq!(Command::parse("outage on").unwrap(), Command::Outage(true));
    assert_eq!(
        Command::parse("  outage   off \r\n").unwrap(),
        Command::Outage(false)
    );
    assert_eq!(Command::parse("stats").unwrap(), Command::Stats);
    assert_eq!(
        Command::parse("delay 50").unwrap(),
        Command::Set(Param::Delay, Scope::Both, 50.0)
    );
    assert_eq!(
        Command::parse("loss b_to_a 0.2").unwrap(),
        Command::Set(Param::Loss, Scope::One(Dir::BToA), 0.2)
    );
    for bad in [
        "",
        "outage",
        "outage maybe",
        "delay",
        "delay x",
        "delay a_to_c 3",
        "warp 9",
    ] {
        assert!(Command::parse(bad).is_err(), "`{bad}` parsed");
    }
}

#[test]
fn uniform_jitter_stays_in_its_band_and_is_clipped_at_zero() {
    let mut rng = StdRng::seed_from_u64(1);
    let draws: Vec<f64> = (0..20_000)
        .map(|_| sample_delay(20.0, 5.0, JitterDist::Uniform, &mut rng).as_secs_f64() * 1e3)
        .collect();
    assert!(draws.iter().all(|&d| (15.0..=25.0).contains(&d)));
    let mean = draws.iter().sum::<f64>() / draws.len() as f64;
    // U(−5, 5) has σ = 5/√3; 4.5 σ of the mean of 20 000 draws ≈ 0.092 ms.
    assert!((mean - 20.0).abs() < 0.092, "mean {mean}");
    let clipped = sample_delay(1.0, 50.0, JitterDist::Uniform, &mut rng);
    assert!(clipped >= Duration::ZERO);
    let zeros = (0..1000)
        .filter(|_| sample_delay(1.0, 50.0, JitterDist::Uniform, &mut rng).is_zero())
        .count();
    // P(1 + U(−50, 50) ≤ 0) = 0.49: clipped draws become exactly 0 (490 ± 4.5·15.8).
    assert!(zeros > 419 && zeros < 561, "{zeros} zero delays of 1000");
}

#[test]
fn normal_jitter_has_the_configured_sigma() {
    let mut rng = StdRng::seed_from_u64(2);
    let n = 40_000;
    let draws: Vec<f64> = (0..n)
        .map(|_| sample_delay(50.0, 4.0, JitterDist::Normal, &mut rng).as_secs_f64() * 1e3)
        .collect();
    let mean = draws.iter().sum::<f64>() / n as f64;
    let var = draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    // 4.5 σ bounds: mean ± 4.5·4/√n, variance ± 4.5·σ²·√(2/n).
    assert!(
        (mean - 50.0).abs() < 4.5 * 4.0 / (n as f64).sqrt(),
        "mean {mean}"
    );
    assert!(
        (var - 16.0).abs() < 4.5 * 16.0 * (2.0 / n as f64).sqrt(),
        "variance {var}"
    );
}

#[test]
fn gilbert_elliott_long_run_loss_is_the_stationary_bad_probability() {
    let params = GilbertElliott {
        p_good_to_bad: 0.02,
        p_bad_to_good: 0.3,
        loss_good: 0.0,
        loss_bad: 1.0,
    };
    let mut model = LossModel::gilbert_elliott(params);
    let mut rng = StdRng::seed_from_u64(3);
    let n = 400_000;
    let lost = (0..n).filter(|_| model.lose(&mut rng)).count();
    let rate = lost as f64 / n as f64;
    // π_bad = 0.02 / 0.32 = 0.0625. Correlated draws: the estimate's variance is inflated by
    // (1 + λ)/(1 − λ), λ = 1 − 0.02 − 0.3 = 0.68, so σ ≈ sqrt(π(1 − π)/n · 5.25) ≈ 0.00088.
    assert!((rate - 0.0625).abs() < 4.5 * 0.00088, "rate {rate}");
}

#[test]
fn release_queue_hands_items_out_by_deadline_and_ties_in_push_order() {
    let queue = ReleaseQueue::new(1 << 20);
    let now = Instant::now();
    let ms = Duration::from_millis;
    for (offset, tag) in [
        (ms(3), "c"),
        (ms(1), "a"),
        (ms(2), "b1"),
        (ms(2), "b2"),
        (ms(0), "z"),
    ] {
        assert!(queue.push(now + offset, tag, 1).unwrap());
    }
    let mut out = Vec::new();
    while out.len() < 5 {
        assert!(queue.wait_due(Wake::Spin(DEFAULT_SPIN), &|| false).unwrap());
        queue
            .drain_due(&mut |at, tag| {
                assert!(Instant::now() >= at, "released before its deadline");
                out.push(tag);
                Ok(true)
            })
            .unwrap();
    }
    assert_eq!(out, ["z", "a", "b1", "b2", "c"]);
    // Byte limit: a push past it is refused (UDP tail drop).
    let small = ReleaseQueue::new(10);
    assert!(small.push(now, (), 8).unwrap());
    assert!(!small.push(now, (), 8).unwrap());
}
