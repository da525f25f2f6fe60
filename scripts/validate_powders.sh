#!/usr/bin/env bash
# granpack against LIGGGHTS 3.8 on powder scenes (docs/validation/powders.md). Needs
# LIGGGHTS: GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh (run here).
#
#   scripts/validate_powders.sh [--quick] [--only lognormal50,poured50,binary50] [--no-new-runs]
#
# The scenes of scripts/py/powders_compare.py (CASES), 3 seeds each in each code, one
# simulation at a time on 1 MPI rank: A. a lognormal powder about 50 µm from the same start
# (granpack's initial spheres settled by both codes, tests/liggghts/in.packing); B. a poured
# monosized 50 µm bed (granpack [insertion] mode = "rate" against fix insert/rate/region,
# tests/liggghts/in.pouring); C. a binary mixture of 80 and 40 µm spheres of two materials
# from the same start (tests/liggghts/in.packing_binary, two atom types), measured by species
# as well, with its early trajectories against LIGGGHTS'. Both codes' beds are measured by
# granpack analyse. Runs already made are reused (a run by another copy of granpack too:
# each run's build is reported); --no-new-runs stops instead of starting a missing one.
# Work in out/powders (GRANPACK_POWDERS_OUT); report docs/validation/powders.md and
# powders_*.png (--quick: 300 spheres, 30 000 steps, 2 seeds, into out/powders-quick/report;
# under a minute). GRANPACK_BIN: the binary to run (default: a release build of this tree).
set -euo pipefail
source "$(dirname "$0")/env.sh"
GRANPACK_WITH_LIGGGHTS=1 "$ROOT/scripts/setup.sh"
cd "$ROOT"
QUICK=0
ONLY=()
NONEW=()
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) QUICK=1 ;;
    --only) ONLY=(--only "$2"); shift ;;
    --no-new-runs) NONEW=(--no-new-runs) ;;
    -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
    *) echo "validate_powders.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
if [ -z "${GRANPACK_BIN:-}" ]; then cargo build --release --quiet; fi
BIN="${GRANPACK_BIN:-$ROOT/target/release/granpack}"
source "$ROOT/scripts/pyenv.sh"
if [ "$QUICK" = 1 ]; then
  WORK="${GRANPACK_POWDERS_OUT:-$ROOT/out/powders-quick}"; REPORT="$WORK/report"; EXTRA=(--quick)
else
  WORK="${GRANPACK_POWDERS_OUT:-$ROOT/out/powders}"; REPORT="$ROOT/docs/validation"; EXTRA=()
fi
"$PY" scripts/py/powders_compare.py --bin "$BIN" --work "$WORK" "${EXTRA[@]}" "${ONLY[@]}" "${NONEW[@]}"
"$PY" scripts/py/powders_report.py --results "$WORK/results.json" --out "$REPORT" \
  --template scripts/py/powders_template.md "${EXTRA[@]}"
echo "validate_powders.sh: report in $REPORT/powders.md"
