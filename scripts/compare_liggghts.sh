#!/usr/bin/env bash
# granpack against LIGGGHTS 3.8 on the paper's Hertz-history packings and impacts
# (docs/validation.md). Needs LIGGGHTS: GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh.
#
#   scripts/compare_liggghts.sh [--quick]
#
# Five 50 µm monosized seeds, the 60 and 70 µm monosized, 50 µm uniform and Gaussian
# cases: both codes start from granpack's initial spheres (written as a LIGGGHTS data
# file) and settle for the same number of steps; the early trajectories are compared
# sphere by sphere and the settled beds are measured by the same code (granpack analyse).
# Settled granpack beds of the paper study (out/paper/runs) are reused when present.
# Work in out/liggghts (GRANPACK_LIGGGHTS_OUT); report in docs/validation/ (--quick:
# 300 spheres, 6000 steps, two seeds, into out/liggghts-quick/report).
set -euo pipefail
source "$(dirname "$0")/env.sh"
GRANPACK_WITH_LIGGGHTS=1 "$ROOT/scripts/setup.sh"
cd "$ROOT"
QUICK=0
for a in "$@"; do
  case "$a" in
    --quick) QUICK=1 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "compare_liggghts.sh: unknown option $a" >&2; exit 2 ;;
  esac
done
if [ -z "${GRANPACK_BIN:-}" ]; then cargo build --release --quiet; fi
BIN="${GRANPACK_BIN:-$ROOT/target/release/granpack}"
source "$ROOT/scripts/pyenv.sh"
if [ "$QUICK" = 1 ]; then
  WORK="${GRANPACK_LIGGGHTS_OUT:-$ROOT/out/liggghts-quick}"; REPORT="$WORK/report"
  EXTRA=(--quick --ntraj 3000)
else
  WORK="${GRANPACK_LIGGGHTS_OUT:-$ROOT/out/liggghts}"; REPORT="$ROOT/docs/validation"
  EXTRA=(--paper-runs "$ROOT/out/paper/runs")
fi
"$PY" scripts/py/liggghts_compare.py --bin "$BIN" --config configs/default.toml \
  --deck tests/liggghts/in.packing --work "$WORK" "${EXTRA[@]}"
"$PY" scripts/py/liggghts_report.py --results "$WORK/results.json" --out "$REPORT" \
  --template scripts/py/liggghts_template.md $([ "$QUICK" = 1 ] && echo --quick)
echo "compare_liggghts.sh: report in $REPORT"
