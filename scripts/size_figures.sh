#!/usr/bin/env bash
# The sizes drawn for configs/examples' lognormal and measured table against their
# targets, by number and by volume (docs/validation/size_distributions.png, 10^5 spheres
# each; --quick: 10^4 spheres, into out/size-figures-quick).
#
#   scripts/size_figures.sh [--quick]
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
QUICK=0
for a in "$@"; do
  case "$a" in
    --quick) QUICK=1 ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "size_figures.sh: unknown option $a" >&2; exit 2 ;;
  esac
done
if [ -z "${GRANPACK_BIN:-}" ]; then cargo build --release --quiet; fi
BIN="${GRANPACK_BIN:-$ROOT/target/release/granpack}"
source "$ROOT/scripts/pyenv.sh"
if [ "$QUICK" = 1 ]; then
  WORK="$ROOT/out/size-figures-quick"; OUT="$WORK/size_distributions.png"; N=10000
else
  WORK="$ROOT/out/size-figures"; OUT="$ROOT/docs/validation/size_distributions.png"; N=100000
fi
"$PY" scripts/py/size_figures.py --bin "$BIN" --work "$WORK" --out "$OUT" --count "$N"
