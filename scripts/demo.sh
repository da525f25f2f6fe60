#!/usr/bin/env bash
# Set-up, release build, then the default scene (the paper's monosized 50 µm case,
# present model) through mpirun; prints the summary. Results go to a new folder under
# out/ so earlier results are never overwritten. Extra arguments go to `granpack run`
# (e.g. --set run.max_steps=20000).
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
cargo build --release --quiet
RANKS="${GRANPACK_RANKS:-2}"
OUT="out/default-$(date +%Y%m%d-%H%M%S)"
mpirun -n "$RANKS" target/release/granpack run configs/default.toml --out "$OUT" "$@"
