//! CommonArgs: defaults, and bad values rejected with errors that name the flag.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use clap::Parser;
use teleop_site::CommonArgs;

#[derive(Parser, Debug)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
}

fn parse(args: &[&str]) -> Result<CommonArgs, String> {
    let argv = std::iter::once("site").chain(args.iter().copied());
    Cli::try_parse_from(argv)
        .map(|c| c.common)
        .map_err(|e| e.to_string())
}

#[test]
fn defaults_match_the_plan() {
    let a = parse(&[]).unwrap();
    assert_eq!(a.session.as_str(), "default");
    assert_eq!(a.axes, 1);
    assert_eq!(a.ts_s, 0.001);
    assert!(a.config.is_none() && a.record.is_none());
    assert!(a.connect.is_empty() && a.listen.is_empty());
    assert_eq!(a.rt_priority, teleop_site::realtime::DEFAULT_PRIORITY);
    a.validate().unwrap();
    assert_eq!(parse(&["--rt-priority", "0"]).unwrap().rt_priority, 0);
    assert_eq!(a.cpu_latency_us.0, None, "no latency request by default");
    assert_eq!(
        parse(&["--cpu-latency-us", "0"]).unwrap().cpu_latency_us.0,
        Some(0)
    );
    assert_eq!(
        parse(&["--cpu-latency-us", "off"])
            .unwrap()
            .cpu_latency_us
            .0,
        None
    );
    assert_eq!(
        parse(&["--cpu-latency-us", "50"]).unwrap().cpu_latency_us.0,
        Some(50)
    );
    for bad in ["-1", "1.5", "soon", "3000000000"] {
        let e = parse(&["--cpu-latency-us", bad]).unwrap_err();
        assert!(e.contains("--cpu-latency-us"), "{bad}: {e}");
    }
    let b = parse(&[
        "--session",
        "lab-2",
        "--axes",
        "6",
        "--ts",
        "0.00025",
        "--connect",
        "tcp/127.0.0.1:1",
        "--connect",
        "udp/127.0.0.1:2",
        "--listen",
        "tcp/127.0.0.1:3",
        "--record",
        "x.mcap",
    ])
    .unwrap();
    assert_eq!((b.session.as_str(), b.axes, b.ts_s), ("lab-2", 6, 0.00025));
    assert_eq!(b.connect.len(), 2);
    assert_eq!(b.period(), std::time::Duration::from_micros(250));
}

#[test]
fn bad_values_name_their_flag() {
    for (args, flag) in [
        (&["--axes", "0"][..], "--axes"),
        (&["--axes", "7"], "--axes"),
        (&["--axes", "two"], "--axes"),
        (&["--ts", "0"], "--ts"),
        (&["--ts", "-0.001"], "--ts"),
        (&["--ts", "NaN"], "--ts"),
        (&["--ts", "inf"], "--ts"),
        (&["--session", "a/b"], "--session"),
        (&["--session", ""], "--session"),
        (&["--session", "x*"], "--session"),
        (&["--rt-priority", "99"], "--rt-priority"),
        (&["--rt-priority", "-1"], "--rt-priority"),
        (&["--rt-priority", "high"], "--rt-priority"),
    ] {
        let e = parse(args).unwrap_err();
        assert!(e.contains(flag), "{args:?}: {e}");
    }
}

#[test]
fn validate_checks_arguments_built_in_code() {
    let mut a = CommonArgs::new("s".parse().unwrap());
    a.validate().unwrap();
    a.axes = 9;
    let e = a.validate().unwrap_err();
    assert!(e.is_usage() && e.to_string().contains("--axes"), "{e}");
    a.axes = 2;
    a.ts_s = 0.0;
    let e = a.validate().unwrap_err();
    assert!(e.is_usage() && e.to_string().contains("--ts"), "{e}");
}
