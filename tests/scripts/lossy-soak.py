#!/usr/bin/env python3
"""The lossy leg of loss_jitter's soak alone: both sites at --playout-ms 11 over Zenoh UDP
through linkem at 20 ms each way, 10 % loss and 20 ± 5 ms jitter switched on once engaged,
for DURATION seconds (default 600); then the sites' playout counts, faults and divergence
trips, and — run with a Python that has `mcap` and `mcap-ros2-support` (the venv `.ci/run`
makes: target/ci-venv/bin/python) — f_ma's chatter per minute and the times of the faults.

Why a script beside the #[ignore]d soak test: on this project's VM a ten-minute run is never
fault-free (the VM stops every process for 50-130 ms about every 120 s), so the test cannot
pass here and its repeats double the wait; this run shows what the buffer does over ten
minutes regardless. Usage (from the workspace, after cargo build --release --workspace):
    target/ci-venv/bin/python tests/scripts/lossy-soak.py [DURATION] [OUT_DIR]
"""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.path.join(ROOT, "target", "release")


def free_port(kind):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def chatter(path):
    """f_ma's RMS change per engaged tick, per minute, and the fault transitions' times."""
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    first, prev, buckets, faults = None, None, {}, []
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        for _, ch, msg, dec in reader.iter_decoded_messages(log_time_order=False):
            t = msg.log_time
            first = t if first is None else first
            if not ch.topic.startswith("teleop/"):  # the plot channel, /live/master
                continue
            if ch.topic.endswith("/events"):
                if dec.reason.startswith("Engaged -> Fading") and "stopping" not in dec.reason:
                    faults.append(round((t - first) / 1e9, 1))
                continue
            if not ch.topic.endswith("/master"):
                continue
            if dec.mode != 1:  # MasterMode::Engaged
                prev = None
                continue
            if prev is not None:
                b = buckets.setdefault(int((t - first) / 60e9), [0.0, 0])
                b[0] += (dec.f_ma[0] - prev) ** 2
                b[1] += 1
            prev = dec.f_ma[0]
    return ["%.2e" % math.sqrt(s / n) for _, (s, n) in sorted(buckets.items())], faults


def main():
    duration = sys.argv[1] if len(sys.argv) > 1 else "600"
    out = sys.argv[2] if len(sys.argv) > 2 else os.path.join(ROOT, "target", "lossy-soak")
    os.makedirs(out, exist_ok=True)
    # The demo's free-then-wall scenario: the slave takes its environment (and runs until
    # stopped), the master its operator (for --duration-s).
    scenario = os.path.join(ROOT, "deploy", "scenario-wall.toml")
    slave_port, link_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
    control = free_port(socket.SOCK_STREAM)
    session = "soak%d" % os.getpid()
    playout = ["--playout-ms", "11"]
    err = lambda name: open(os.path.join(out, name + ".err"), "w")
    slave = subprocess.Popen(
        [os.path.join(BIN, "slave-site"), "--session", session, "--listen",
         "udp/127.0.0.1:%d" % slave_port, "--scenario", scenario, "--record",
         os.path.join(out, "slave.mcap"), "--summary", os.path.join(out, "slave.json")] + playout,
        stdout=subprocess.DEVNULL, stderr=err("slave"))
    link = subprocess.Popen(
        [os.path.join(BIN, "linkem"), "--listen", "udp/127.0.0.1:%d" % link_port, "--target",
         "udp/127.0.0.1:%d" % slave_port, "--control", "127.0.0.1:%d" % control,
         "--delay-ms", "20"], stdout=subprocess.DEVNULL, stderr=err("linkem"))
    time.sleep(1)
    master = subprocess.Popen(
        [os.path.join(BIN, "master-site"), "run", "--quiet", "--session", session, "--connect",
         "udp/127.0.0.1:%d" % link_port, "--scenario", scenario, "--record",
         os.path.join(out, "master.mcap"), "--summary", os.path.join(out, "master.json"),
         "--preset", "kappa5", "--cache-dir", os.path.join(out, "cache"), "--pade-order", "2",
         "--delay-ms", "20", "--duration-s", duration] + playout,
        stdout=subprocess.DEVNULL, stderr=err("master"))
    # Loss-free until engaged: Zenoh does not retransmit a lost declaration on UDP.
    time.sleep(5)
    conn = socket.create_connection(("127.0.0.1", control)).makefile("rw")
    for cmd in ["loss both 0.1", "jitter both 5"]:
        conn.write(cmd + "\n")
        conn.flush()
        assert json.loads(conn.readline())["ok"], cmd
    print("loss and jitter on; running %s s" % duration, flush=True)
    master.wait()
    slave.send_signal(signal.SIGINT)
    slave.wait()
    link.terminate()
    link.wait()
    m = json.load(open(os.path.join(out, "master.json")))
    s = json.load(open(os.path.join(out, "slave.json")))
    keys = ["stopped_by", "faults", "engagements", "divergence_trips", "playout"]
    print("master:", json.dumps({**{k: m[k] for k in keys},
                                 "deadline_misses": m["loop_timing"]["deadline_misses"]}))
    print("slave:", json.dumps({k: s[k] for k in ["watchdog_trips", "safe_entries", "playout"]}))
    try:
        per_minute, faults = chatter(os.path.join(out, "master.mcap"))
        print("faults at (s from the start):", faults)
        print("f_ma change per tick, RMS per minute (N):", per_minute)
    except ImportError:
        print("(no mcap reader in this Python: chatter not computed)")
    return 0 if m["divergence_trips"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
