#!/usr/bin/env bash
# Benchmark (not a test): the default scene settling for a fixed number of steps.
#  1. granpack, contact.model=hertz_history, 1 rank;
#  2. LIGGGHTS 3.8 on ../shared/reference/liggghts/in.mono50_hertz_history, same steps
#     (when `liggghts` is installed: GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh);
#  3. granpack, present model (the paper's), 1 rank.
# Prints particle-steps/s of each and the granpack/LIGGGHTS ratio, measured in one run.
# BENCH_STEPS (default 200000: pouring and settling of the whole bed).
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
cargo build --release --quiet
STEPS="${BENCH_STEPS:-200000}"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
N=4500
stat() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"; }

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "steps: $STEPS, particles: $N"

run_gp() { # name, extra --set args...
  local name="$1"; shift
  RUST_LOG=warn target/release/granpack run configs/default.toml --out "$TMP/$name" \
    --set run.max_steps="$STEPS" --set run.stop_at_equilibrium=false "$@" >/dev/null
  stat "$TMP/$name/stats.json" particle_steps_per_second
}

GP_HH=$(run_gp hh --set contact.model=hertz_history)
printf 'granpack  hertz_history 1 rank : %.4g particle-steps/s\n' "$GP_HH"

LIG_IN="$ROOT/../shared/reference/liggghts/in.mono50_hertz_history"
if command -v liggghts >/dev/null && [ -f "$LIG_IN" ]; then
  mkdir -p "$TMP/lig" && cp "$LIG_IN" "$TMP/lig/in.scene"
  (cd "$TMP/lig" && liggghts -var nsteps "$STEPS" -in in.scene -log log.lammps >/dev/null)
  # The second "Loop time" is the settling run (the first is the 1-step insertion).
  LIG_T=$(grep "^Loop time" "$TMP/lig/log.lammps" | tail -1 | awk '{print $4}')
  LIG=$(python3 -c "print($STEPS*$N/$LIG_T)")
  printf 'LIGGGHTS  hertz_history 1 rank : %.4g particle-steps/s\n' "$LIG"
  printf 'ratio granpack / LIGGGHTS      : %.3f\n' "$(python3 -c "print($GP_HH/$LIG)")"
else
  echo "LIGGGHTS not installed: no ratio (GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh)"
fi

GP_PR=$(run_gp present)
printf 'granpack  present       1 rank : %.4g particle-steps/s\n' "$GP_PR"
