#!/usr/bin/env python3
"""Time SLICOT SB10AD (through slycot) against teleop-synth's `hinfsyn` on the same plants.

Usage: slycot_compare.py OURS_JSONL FILE.json...   (run by slycot_compare.sh, which builds and
runs `examples/time_hinfsyn` to produce OURS_JSONL, one JSON object per plant file).

SLICOT is called as the reference fixtures were made: `sb10ad(..., gamma=1e4, job=1,
gtol=1e-6)`, i.e. bisection from γ = 1e4 down to an absolute step below gtol. Set
OPENBLAS_NUM_THREADS=1 (the wrapper does): the matrices are too small for threads, and a
threaded BLAS on a busy 2-core machine makes the SLICOT times noisy and slow.
"""
import json, sys, time, os
import numpy as np
import slycot

REPS = int(os.environ.get("REPS", "50"))
GAMMA0, GTOL = 1e4, 1e-6


def load(path):
    fx = json.load(open(path))
    p = fx["plant"]
    A = np.array(p["a"], dtype=float)
    n = A.shape[0]
    D = np.array(p["d"], dtype=float)
    B = np.array(p["b"], dtype=float).reshape(n, D.shape[1])
    C = np.array(p["c"], dtype=float).reshape(D.shape[0], n)
    return A, B, C, D, int(fx.get("nmeas", 2)), int(fx.get("ncon", 2))


def time_sb10ad(A, B, C, D, nmeas, ncon):
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    args = (n, m, p, ncon, nmeas, GAMMA0, A, B, C, D)
    gamma = slycot.sb10ad(*args, job=1, gtol=GTOL)[0]  # warm-up, and the value
    times = []
    for _ in range(REPS):
        t0 = time.perf_counter()
        slycot.sb10ad(*args, job=1, gtol=GTOL)
        times.append(time.perf_counter() - t0)
    return float(gamma), float(np.median(times))


def main():
    ours = {}
    for line in open(sys.argv[1]):
        line = line.strip()
        if line:
            o = json.loads(line)
            ours[os.path.abspath(o["file"])] = o
    rows = []
    print(f"{'plant':28s} {'n':>3s} {'gamma SLICOT':>14s} {'gamma ours':>14s} {'rel':>8s} "
          f"{'SLICOT ms':>10s} {'ours ms':>9s} {'ours/SLICOT':>11s}")
    for path in sys.argv[2:]:
        A, B, C, D, nmeas, ncon = load(path)
        g_s, t_s = time_sb10ad(A, B, C, D, nmeas, ncon)
        o = ours[os.path.abspath(path)]
        g_o, t_o = o["gamma"], o["median_s"]
        ratio = t_o / t_s
        rows.append(ratio)
        print(f"{os.path.basename(path):28s} {A.shape[0]:3d} {g_s:14.8g} {g_o:14.8g} "
              f"{abs(g_o - g_s) / g_s:8.1e} {1e3 * t_s:10.3f} {1e3 * t_o:9.3f} {ratio:11.3f}")
    print(f"median ratio ours/SLICOT: {np.median(rows):.3f}  (max {np.max(rows):.3f}), "
          f"{REPS} repetitions each, medians")


if __name__ == "__main__":
    main()
