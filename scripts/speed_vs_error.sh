#!/usr/bin/env bash
# Speed against error: what each knob costs in accuracy (docs/speed-vs-error.md).
#
#   scripts/speed_vs_error.sh [--quick] [--only PARTS] [--ranks N] [--fractions LIST]
#
# PARTS (comma-separated, default all): two_body, beds, cutoffs, skins, components.
# LIST: the beds' dt / T_R values (comma-separated; default 0.023 ... 1.0, the smallest
# takes four times the paper's steps).
# Runs are cached in out/speed-vs-error (GRANPACK_SVE_OUT): delete a run's folder to redo
# it. Speeds are wall times of runs made one after the other: run this on a quiet machine.
# --quick: a few impacts and 300-sphere beds, report into out/speed-vs-error-quick.
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
QUICK=0 ONLY="two_body,beds,cutoffs,skins,components" RANKS=1 FRACTIONS=""
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) QUICK=1; shift ;;
    --only) ONLY="$2"; shift 2 ;;
    --ranks) RANKS="$2"; shift 2 ;;
    --fractions) FRACTIONS="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "speed_vs_error.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
if [ -z "${GRANPACK_BIN:-}" ]; then cargo build --release --quiet; fi
BIN="${GRANPACK_BIN:-$ROOT/target/release/granpack}"
source "$ROOT/scripts/pyenv.sh"
if [ "$QUICK" = 1 ]; then
  WORK="${GRANPACK_SVE_OUT:-$ROOT/out/speed-vs-error-quick}"; REPORT="$WORK/report/speed-vs-error.md"
  EXTRA=(--quick)
else
  WORK="${GRANPACK_SVE_OUT:-$ROOT/out/speed-vs-error}"; REPORT="$ROOT/docs/speed-vs-error.md"
  EXTRA=()
fi
mkdir -p "$(dirname "$REPORT")"
"$PY" scripts/py/speed_vs_error.py --bin "$BIN" --config configs/default.toml --work "$WORK" \
  --ranks "$RANKS" --only "$ONLY" --fractions "$FRACTIONS" "${EXTRA[@]}"
"$PY" scripts/py/speed_vs_error_report.py --results "$WORK/results.json" --out "$REPORT" \
  --template scripts/py/speed_vs_error_template.md --paper-runs "$ROOT/out/paper/runs" "${EXTRA[@]}"
echo "speed_vs_error.sh: report in $REPORT"
