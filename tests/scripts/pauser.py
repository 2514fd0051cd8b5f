#!/usr/bin/env python3
"""Pause the processes of a session irregularly and independently (issue 18): SIGSTOP one for a
random burst, SIGCONT it, each process on its own random schedule, so that one site or linkem is
frozen while the others run — as a throttled VM freezes whatever ran on a stopped vCPU, which
the guest kernel cannot migrate away (a SCHED_FIFO spinner, `teleop-steal`, can be: the sites'
loops then move to the other CPU and barely notice).

    tests/scripts/pauser.py [--percent P] [--burst-ms MIN..MAX] [--seed S] NAME...

Each NAME is matched against the processes' command lines (`pgrep -f NAME`), re-scanned every
0.2 s, so processes that start later are paused too. Each process is stopped about P % of the
time (default 10) in bursts drawn uniformly from MIN..MAX ms (default 5..30). Stops at SIGINT or
SIGTERM, continuing every process it stopped, and prints per process the pauses and the time
stopped as JSON. Needs permission to signal them (the same user, or root).
"""
import argparse, json, os, random, signal, subprocess, sys, threading, time

def parse_range(text):
    lo, _, hi = text.partition("..")
    lo, hi = float(lo), float(hi or lo)
    if not (0 < lo <= hi <= 1000):
        raise argparse.ArgumentTypeError(f"--burst-ms {text}: give MS or MIN..MAX, 0 < MIN <= MAX <= 1000")
    return lo, hi

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--percent", type=float, default=10.0)
    ap.add_argument("--burst-ms", type=parse_range, default=(5.0, 30.0))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("names", nargs="+")
    a = ap.parse_args()
    if not (0 < a.percent <= 50):
        sys.exit("pauser: --percent must be above 0 and at most 50")
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    me = os.getpid()
    report, lock, threads = {}, threading.Lock(), {}

    def pause_loop(pid, seed):
        rng = random.Random(seed)
        mean_burst = 0.5 * sum(a.burst_ms) * 1e-3
        mean_gap = mean_burst * (100 - a.percent) / a.percent
        pauses, stopped_s = 0, 0.0
        while not stop.is_set():
            if stop.wait(mean_gap * rng.uniform(0.2, 1.8)):
                break
            burst = rng.uniform(*a.burst_ms) * 1e-3
            try:
                os.kill(pid, signal.SIGSTOP)
            except ProcessLookupError:
                break
            t0 = time.monotonic()
            time.sleep(burst)
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                break
            pauses += 1
            stopped_s += time.monotonic() - t0
        try:
            os.kill(pid, signal.SIGCONT)
        except ProcessLookupError:
            pass
        with lock:
            report[pid] = {"pauses": pauses, "stopped_s": round(stopped_s, 3)}

    n = 0
    while not stop.is_set():
        for name in a.names:
            out = subprocess.run(["pgrep", "-f", name], capture_output=True, text=True).stdout
            for pid in map(int, out.split()):
                if pid != me and pid not in threads:
                    n += 1
                    t = threading.Thread(target=pause_loop, args=(pid, a.seed * 1000 + n), daemon=True)
                    threads[pid] = t
                    t.start()
        stop.wait(0.2)
    for t in threads.values():
        t.join(timeout=2)
    print(json.dumps({"percent": a.percent, "burst_ms": a.burst_ms, "processes": report}))

if __name__ == "__main__":
    main()
