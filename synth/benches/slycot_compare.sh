#!/usr/bin/env bash
# Compare teleop-synth's hinfsyn with SLICOT SB10AD (slycot from PyPI) on the reference plants:
# every reference/hinfsyn fixture and the κ₁…κ₅ plants. Prints a table with ours/SLICOT.
#
# Usage: synth/benches/slycot_compare.sh [REPS]      (from anywhere in the checkout)
# Creates (or reuses) a virtualenv in target/slycot-venv with `pip install slycot numpy`.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
ref="${TELEOP_REFERENCE_DIR:-$root/../shared/reference}"
[ -d "$ref" ] || ref="$root/../../shared/reference"
[ -d "$ref" ] || { echo "reference fixtures not found (set TELEOP_REFERENCE_DIR)" >&2; exit 1; }
export REPS="${1:-50}"
venv="$root/target/slycot-venv"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c 'import slycot, numpy' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet slycot numpy
fi
# Single-threaded BLAS: the matrices are tiny; threads only add noise on a shared 2-core box.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
files=("$ref"/hinfsyn/*.json "$ref"/paper/kappa[1-5].json)
cd "$root"
cargo build --release -p teleop-synth --example time_hinfsyn --quiet
ours="$(mktemp)"
trap 'rm -f "$ours"' EXIT
"$root/target/release/examples/time_hinfsyn" --reps "$REPS" "${files[@]}" > "$ours"
"$venv/bin/python" "$here/slycot_compare.py" "$ours" "${files[@]}"
