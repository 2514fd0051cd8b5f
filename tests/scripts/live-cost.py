#!/usr/bin/env python3
"""What the live view (issue 12) or the ROS 2 mirror (issue 11, `--view ros2`) costs the
master, side by side in one run.

Alternates `master-site demo` without `--live` and with it plus one reading client (the
Python `websockets` client of master-site/tests/python/foxglove_client.py), and per run reads:
the master loop's period error p99 and its deadline misses (the loop's own and the host's,
from run-summaries.json), the CPU of the live view's threads (`teleop-live`, and the SDK's
`tokio-rt-worker`s) over a window in the middle of the run, as a share of one core, and the
host's steal over the window and over the whole run. Prints one line per run, the medians and
the ratio of the period-error p99 medians (live on over off) over all runs, and the median of
the per-round ratios over the rounds the host left calm (`--max-steal`).

    tests/scripts/live-cost.py [--view live|ros2] [--runs 5] [--window-s 4] [--python PY]
        [--max-steal PCT]

With `--view ros2` the demo runs with `--ros2` (both sites mirror to ROS 2; no subscriber, so
Zenoh routes the puts nowhere: the mirror's own cost) and the CPU is the `ros2-mirror`
thread's.

PY defaults to target/ci-venv/bin/python (`.ci/run` installs websockets there). Build first:
`cargo build --release --workspace`.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HZ = os.sysconf("SC_CLK_TCK")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CLIENT = os.path.join(ROOT, "master-site/tests/python/foxglove_client.py")
VIEW_THREADS = {"live": ("teleop-live", "tokio-rt-worker"), "ros2": ("ros2-mirror",)}


def live_ticks(pid, threads):
    """utime + stime ticks of the live view's threads of `pid`."""
    total = 0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                stat = f.read()
        except FileNotFoundError:
            continue
        comm = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        if comm.startswith(threads):
            total += int(fields[11]) + int(fields[12])
    return total


def steal():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:9]]
    return v[7], sum(v)


def run(live, window_s, python, port, view):
    out = tempfile.mkdtemp(prefix="live-cost-")
    args = [os.path.join(ROOT, "target/release/master-site"), "demo", "--duration-s",
            str(window_s + 4), "--quiet", "--out", out]
    if live and view == "live":
        args += ["--live", f"127.0.0.1:{port}"]
    elif live:
        args += ["--ros2"]
    run_s0, run_a0 = steal()
    demo = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    client = None
    time.sleep(2.0)
    if live and view == "live":
        client = subprocess.Popen([python, CLIENT, "listen", f"ws://127.0.0.1:{port}",
                                   str(window_s + 1), os.path.join(out, "client.json")])
        time.sleep(0.5)
    threads = VIEW_THREADS[view]
    t0, (s0, a0) = live_ticks(demo.pid, threads), steal()
    time.sleep(window_s)
    t1, (s1, a1) = live_ticks(demo.pid, threads), steal()
    if client:
        client.wait()
    demo.wait()
    run_s1, run_a1 = steal()
    m = json.load(open(os.path.join(out, "run-summaries.json")))["master"]
    t = m["loop_timing"]
    return {
        "live": live,
        "period_error_p99_us": t["period_error_us"]["p99"],
        "misses": t["deadline_misses"],
        "misses_own": t["deadline_misses"] - t["deadline_misses_not_running"],
        "live_cpu_pct": 100.0 * (t1 - t0) / HZ / window_s,
        "steal_pct": 100.0 * (s1 - s0) / max(1, a1 - a0),
        # Over the whole run, as the summary's period error is.
        "run_steal_pct": 100.0 * (run_s1 - run_s0) / max(1, run_a1 - run_a0),
        "records": (m.get(view) or {}).get("records", (m.get(view) or {}).get("published")),
        "dropped": (m.get(view) or {}).get("dropped"),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--view", choices=("live", "ros2"), default="live")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--window-s", type=float, default=4.0)
    ap.add_argument("--python", default=os.path.join(ROOT, "target/ci-venv/bin/python"))
    ap.add_argument("--port", type=int, default=8795)
    ap.add_argument("--max-steal", type=float, default=1.0, metavar="PCT",
                    help="rounds in which the host stole more than PCT %% of the CPU over either "
                         "run are left out of the paired ratio (the period error is the host's "
                         "then: 2.7 ms at p99 at 27 %% stolen against 5-50 us on a calm host)")
    a = ap.parse_args()
    rows, pairs = [], []
    for i in range(a.runs):
        pair = []
        for live in (False, True):
            r = run(live, a.window_s, a.python, a.port, a.view)
            rows.append(r)
            pair.append(r)
            print(json.dumps(r), flush=True)
        pairs.append(pair)
    calm = [(off, on) for off, on in pairs
            if max(off["run_steal_pct"], on["run_steal_pct"]) <= a.max_steal]
    if calm:
        ratios = [on["period_error_p99_us"] / max(off["period_error_p99_us"], 1e-9)
                  for off, on in calm]
        print(f"calm rounds (host steal <= {a.max_steal} % over both runs): {len(calm)} of "
              f"{len(pairs)}; period error p99 live/off per round: "
              f"{', '.join(f'{x:.2f}' for x in ratios)}; median {statistics.median(ratios):.2f}; "
              f"medians off {statistics.median(o['period_error_p99_us'] for o, _ in calm):.1f} us, "
              f"live {statistics.median(l['period_error_p99_us'] for _, l in calm):.1f} us")
    else:
        print(f"no calm round (host steal <= {a.max_steal} % over both runs) in {len(pairs)}")
    med = lambda live, k: statistics.median(r[k] for r in rows if r["live"] == live)
    off, on = med(False, "period_error_p99_us"), med(True, "period_error_p99_us")
    print(f"period error p99 median: off {off:.1f} us, live {on:.1f} us, ratio {on / off:.2f}; "
          f"live threads' CPU median {med(True, 'live_cpu_pct'):.2f} % of a core; "
          f"own misses median off {med(False, 'misses_own')}, live {med(True, 'misses_own')}; "
          f"steal median {statistics.median(r['steal_pct'] for r in rows):.1f} %")


if __name__ == "__main__":
    sys.exit(main())
