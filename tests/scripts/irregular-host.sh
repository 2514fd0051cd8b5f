#!/usr/bin/env bash
# The demo on a host that pauses its processes (issue 18): N runs of each variant, side by side.
#
#   tests/scripts/irregular-host.sh [--runs N] [--delay-ms D] [--steal "TELEOP-STEAL ARGS"]
#                                   [--pause "PAUSER ARGS"] [VARIANT...]
#
# VARIANT is a set of extra `master-site demo` flags in one word, commas for spaces: `default`
# (none), `no-catch-up` (--no-catch-up), `playout-5` (--playout-ms,5), or any such list, e.g.
# `--no-catch-up,--playout-ms,5`. Default variants: default and no-catch-up. The runs of the
# variants alternate, so a host whose behaviour drifts treats them alike. With --steal the
# whole set runs under `teleop-steal ARGS` (e.g. "--percent 10 --pattern independent
# --burst-ms 4..30"; root); without it, under whatever the host does (a throttled VM is the
# irregular host this is for). With --pause, tests/scripts/pauser.py ARGS (e.g. "--percent 10
# --burst-ms 5..30") SIGSTOPs the demo's master, its slave-site and its linkem each on its own
# random schedule: one frozen while the others run, as a throttled VM freezes what ran on a
# stopped vCPU. Prints one line per run — deadline misses of both sites, the
# divergence trip, the tracking RMS — and per variant the trips and the median tracking.
# Not part of CI.
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=5 delay=20 steal="" pause=""
variants=()
while [ $# -gt 0 ]; do
    case "$1" in
        --runs) runs="$2"; shift ;;
        --delay-ms) delay="$2"; shift ;;
        --steal) steal="$2"; shift ;;
        --pause) pause="$2"; shift ;;
        -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
        *) variants+=("$1") ;;
    esac
    shift
done
[ ${#variants[@]} -gt 0 ] || variants=(default no-catch-up)
cargo build --release -p master-site -p teleop-tools -p slave-site -p teleop-tests --quiet
out=$(mktemp -d /tmp/irregular-host.XXXX)
if [ -n "$steal" ]; then
    # shellcheck disable=SC2086
    target/release/teleop-steal $steal > "$out/steal.json" &
    spid=$!
    trap 'kill -INT $spid 2>/dev/null || true' EXIT
    sleep 0.5
fi
if [ -n "$pause" ]; then
    # shellcheck disable=SC2086
    python3 tests/scripts/pauser.py $pause '^target/release/master-site demo' \
        'release/slave-site --session demo-' 'release/linkem ' > "$out/pause.json" &
    ppid_=$!
    trap 'kill -INT $ppid_ 2>/dev/null || true; [ -z "${spid:-}" ] || kill -INT $spid 2>/dev/null || true' EXIT
fi
flags_of() {
    case "$1" in
        default) ;;
        no-catch-up) echo --no-catch-up ;;
        playout-*) echo --playout-ms "${1#playout-}" ;;
        *) echo "${1//,/ }" ;;
    esac
}
for i in $(seq 1 "$runs"); do
    for v in "${variants[@]}"; do
        d="$out/$v-$i"
        # shellcheck disable=SC2046
        rc=0; timeout 120 target/release/master-site demo --quiet --duration-s 5 --delay-ms "$delay" \
            --out "$d" $(flags_of "$v") > "$d.log" 2>&1 || rc=$?
        python3 - "$d" "$v" "$i" "$rc" <<'PY'
import json, sys
d, v, i, rc = sys.argv[1:]
try:
    s = json.load(open(f"{d}/run-summaries.json")); m, sl = s["master"], s["slave"]
    r = json.load(open(f"{d}/report.json"))
    print(f"{v:>14} run {i}: exit {rc}, misses master {m['loop_timing']['deadline_misses']} slave "
          f"{sl['loop_timing']['deadline_misses']}, divergence trips {m['divergence_trips']}, "
          f"tracking {1e3 * (r.get('position_tracking_rms_m') or float('nan')):.3f} mm", flush=True)
except Exception as e:
    print(f"{v:>14} run {i}: exit {rc}, no summary ({e})", flush=True)
PY
    done
done | tee "$out/runs.txt"
python3 - "$out/runs.txt" <<'PY'
import re, statistics, sys
rows = {}
for line in open(sys.argv[1]):
    m = re.match(r"\s*(\S+) run \d+: exit (\d+).*?divergence trips (\d+), tracking ([\d.]+) mm", line)
    v = line.split()[0]
    rows.setdefault(v, []).append(m.groups() if m else None)
for v, rs in rows.items():
    ok = [r for r in rs if r]
    trips = sum(int(r[2]) for r in ok) + sum(1 for r in rs if not r)
    track = statistics.median(float(r[3]) for r in ok) if ok else float("nan")
    print(f"{v}: {len(rs)} runs, {trips} divergence trips or failed runs, median tracking {track:.3f} mm")
PY
[ -z "$steal" ] || { kill -INT $spid; wait $spid || true; echo "teleop-steal took: $(cat "$out/steal.json")"; }
[ -z "$pause" ] || { kill -INT $ppid_; wait $ppid_ || true; echo "pauser: $(cat "$out/pause.json")"; }
trap - EXIT
echo "files in $out"
