#!/usr/bin/env python3
"""CPU of every process and thread of `master-site demo` while it runs (issue 18, item 5).

Starts the demo, waits until its loops have run for WARMUP_S, reads utime + stime of every
thread of the demo and of its children (slave-site, linkem) from /proc, reads them again
WINDOW_S later, and prints each process's share of one core, the busiest threads, the total
and the host's steal over the window. Repeats the run --runs times and prints the medians.

    tests/scripts/demo-cpu.py [--runs 3] [--window-s 4] [-- DEMO ARGS...]

DEMO ARGS default to `--delay-ms 20 --duration-s 8`; the binary is target/release/master-site
(build it first: `cargo build --release --workspace`).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

HZ = os.sysconf("SC_CLK_TCK")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def thread_ticks(pid):
    """{(pid, tid, comm): utime + stime ticks} of every thread of pid (empty if it is gone)."""
    out = {}
    try:
        comm_p = open(f"/proc/{pid}/comm").read().strip()
        for tid in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                stat = f.read()
            comm = stat[stat.index("(") + 1 : stat.rindex(")")]
            fields = stat[stat.rindex(")") + 2 :].split()
            out[(comm_p, int(tid), comm)] = int(fields[11]) + int(fields[12])
    except (FileNotFoundError, ProcessLookupError):
        pass
    return out


def children(pid):
    """Direct children of pid."""
    kids = []
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{tid}/children") as f:
                kids += [int(k) for k in f.read().split()]
    except FileNotFoundError:
        pass
    return kids


def tree(pid):
    """pid and all its descendants."""
    todo, seen = [pid], []
    while todo:
        p = todo.pop()
        seen.append(p)
        todo += children(p)
    return seen


def snapshot(pid):
    ticks = {}
    for p in tree(pid):
        ticks.update(thread_ticks(p))
    return ticks


def steal():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:9]]
    return v[7], sum(v)


def one_run(demo_args, warmup_s, window_s):
    out = tempfile.mkdtemp(prefix="demo-cpu-")
    binary = os.path.join(ROOT, "target/release/master-site")
    if not os.path.exists(binary):
        sys.exit(f"{binary} is missing: cargo build --release --workspace")
    proc = subprocess.Popen(
        [binary, "demo", "--out", out, *demo_args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    time.sleep(warmup_s)
    s0, t0, w0 = snapshot(proc.pid), steal(), time.monotonic()
    time.sleep(window_s)
    s1, t1, w1 = snapshot(proc.pid), steal(), time.monotonic()
    code = proc.wait()
    wall = w1 - w0
    per_thread = {k: (s1[k] - s0.get(k, 0)) / HZ / wall for k in s1}
    per_proc = {}
    for (proc_name, _, _), share in per_thread.items():
        per_proc[proc_name] = per_proc.get(proc_name, 0.0) + share
    stolen = (t1[0] - t0[0]) / max(1, t1[1] - t0[1])
    return code, per_proc, per_thread, stolen


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--warmup-s", type=float, default=2.5, help="time before the window opens")
    ap.add_argument("--window-s", type=float, default=4.0, help="length of the measured window")
    ap.add_argument("demo", nargs="*", help="arguments for `master-site demo` (after --)")
    a = ap.parse_args()
    demo_args = a.demo or ["--delay-ms", "20", "--duration-s", "8"]
    totals, procs = [], {}
    for r in range(a.runs):
        code, per_proc, per_thread, stolen = one_run(demo_args, a.warmup_s, a.window_s)
        total = sum(per_proc.values())
        totals.append(total)
        for k, v in per_proc.items():
            procs.setdefault(k, []).append(v)
        busiest = sorted(per_thread.items(), key=lambda kv: -kv[1])[:8]
        print(f"run {r + 1}: exit {code}, total {100 * total:.0f} % of a core, host steal "
              f"{100 * stolen:.1f} %")
        print("  " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in sorted(per_proc.items())))
        print("  busiest threads: " + ", ".join(
            f"{p}/{c} {100 * v:.0f} %" for (p, _, c), v in busiest))
    print(f"median of {a.runs}: total {100 * statistics.median(totals):.0f} % of a core; " + ", ".join(
        f"{k} {100 * statistics.median(v):.0f} %" for k, v in sorted(procs.items())))


if __name__ == "__main__":
    main()
