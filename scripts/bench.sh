#!/usr/bin/env bash
# Benchmark (not a test): the default scene settling for a fixed number of steps.
#  1. granpack and LIGGGHTS 3.8 (../shared/reference/liggghts/in.mono50_hertz_history,
#     when `liggghts` is installed: GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh), Hertz-history
#     model, on 1 rank and on 2 ranks (LIGGGHTS split along x: -var px 2);
#  2. granpack, present model (the paper's), 1 and 2 ranks.
# Prints particle-steps/s of each and the ratios, measured in one run.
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

run_gp() { # ranks, name, extra --set args...
  local ranks="$1" name="$2"; shift 2
  RUST_LOG=warn mpirun -n "$ranks" target/release/granpack run configs/default.toml --out "$TMP/$name" \
    --set run.max_steps="$STEPS" --set run.stop_at_equilibrium=false "$@" >/dev/null
  stat "$TMP/$name/stats.json" particle_steps_per_second
}
ratio() { python3 -c "print(f'{$1/$2:.3f}')"; }

LIG_IN="$ROOT/../shared/reference/liggghts/in.mono50_hertz_history"
run_lig() { # ranks
  local dir="$TMP/lig$1"
  mkdir -p "$dir" && cp "$LIG_IN" "$dir/in.scene"
  (cd "$dir" && mpirun -n "$1" liggghts -var px "$1" -var nsteps "$STEPS" -in in.scene -log log.lammps >/dev/null)
  # The second "Loop time" is the settling run (the first is the 1-step insertion).
  local t
  t=$(grep "^Loop time" "$dir/log.lammps" | tail -1 | awk '{print $4}')
  python3 -c "print($STEPS*$N/$t)"
}

HH1=$(run_gp 1 hh1 --set contact.model=hertz_history)
HH2=$(run_gp 2 hh2 --set contact.model=hertz_history)
printf 'granpack  hertz_history 1 rank  : %.4g particle-steps/s\n' "$HH1"
printf 'granpack  hertz_history 2 ranks : %.4g particle-steps/s  (speed-up %s)\n' "$HH2" "$(ratio "$HH2" "$HH1")"
if command -v liggghts >/dev/null && [ -f "$LIG_IN" ]; then
  L1=$(run_lig 1)
  L2=$(run_lig 2)
  printf 'LIGGGHTS  hertz_history 1 rank  : %.4g particle-steps/s\n' "$L1"
  printf 'LIGGGHTS  hertz_history 2 ranks : %.4g particle-steps/s  (speed-up %s)\n' "$L2" "$(ratio "$L2" "$L1")"
  echo "ratio granpack / LIGGGHTS, 1 rank  : $(ratio "$HH1" "$L1")"
  echo "ratio granpack / LIGGGHTS, 2 ranks : $(ratio "$HH2" "$L2")"
else
  echo "LIGGGHTS not installed: no ratio (GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh)"
fi

P1=$(run_gp 1 p1)
P2=$(run_gp 2 p2)
printf 'granpack  present       1 rank  : %.4g particle-steps/s\n' "$P1"
printf 'granpack  present       2 ranks : %.4g particle-steps/s  (speed-up %s)\n' "$P2" "$(ratio "$P2" "$P1")"
