#!/usr/bin/env bash
# Benchmark (not a test): the default scene settling for a fixed number of steps.
#  1. granpack and LIGGGHTS 3.8 (bench/liggghts/in.mono50_hertz_history,
#     when `liggghts` is installed: GRANPACK_WITH_LIGGGHTS=1 scripts/setup.sh), Hertz-history
#     model, on 1 rank and on 2 ranks (LIGGGHTS split along x: -var px 2);
#  2. granpack, present model (the paper's), 1 and 2 ranks.
# Prints particle-steps/s of each and the ratios, measured in one run.
# BENCH_STEPS (default 200000: pouring and settling of the whole bed).
# BENCH_BASELINE=/path/to/granpack: also run that build right after each granpack case
#   on 1 rank and print this build / baseline (two builds side by side in one run);
#   BENCH_BASELINE_CONFIG: the scene file it reads (default configs/default.toml; an
#   older build may not know keys the file has gained: pass it the file of its revision).
# BENCH_SECTIONS (default "hh present checkpoints"): which sections to run.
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

SECTIONS="${BENCH_SECTIONS:-hh present checkpoints}"
section() { [[ " $SECTIONS " == *" $1 "* ]]; }
run_gp() { # ranks, name, extra --set args...  (GP_BIN: the binary, default this build)
  local ranks="$1" name="$2"; shift 2
  RUST_LOG=warn mpirun -n "$ranks" "${GP_BIN:-target/release/granpack}" run "${GP_CONFIG:-configs/default.toml}" --out "$TMP/$name" \
    --set run.max_steps="$STEPS" --set run.stop_at_equilibrium=false "$@" >/dev/null
  stat "$TMP/$name/stats.json" particle_steps_per_second
}
ratio() { python3 -c "print(f'{$1/$2:.3f}')"; }

LIG_IN="$ROOT/bench/liggghts/in.mono50_hertz_history"
run_lig() { # ranks
  local dir="$TMP/lig$1"
  mkdir -p "$dir" && cp "$LIG_IN" "$dir/in.scene"
  (cd "$dir" && mpirun -n "$1" liggghts -var px "$1" -var nsteps "$STEPS" -in in.scene -log log.lammps >/dev/null)
  # The second "Loop time" is the settling run (the first is the 1-step insertion).
  local t
  t=$(grep "^Loop time" "$dir/log.lammps" | tail -1 | awk '{print $4}')
  python3 -c "print($STEPS*$N/$t)"
}

# This build against BENCH_BASELINE on one case, the two runs back to back.
baseline() { # label, value of this build, name, extra --set args...
  local label="$1" mine="$2" name="$3"; shift 3
  [ -n "${BENCH_BASELINE:-}" ] || return 0
  local base
  base=$(GP_BIN="$BENCH_BASELINE" GP_CONFIG="${BENCH_BASELINE_CONFIG:-configs/default.toml}" run_gp 1 "base-$name" "$@")
  printf 'baseline  %-20s : %.4g particle-steps/s; this build / baseline %s\n' "$label" "$base" "$(ratio "$mine" "$base")"
}

if section hh; then
HH1=$(run_gp 1 hh1 --set contact.model=hertz_history)
baseline "hertz_history 1 rank" "$HH1" hh1 --set contact.model=hertz_history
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
fi

if section present; then
P1=$(run_gp 1 p1)
baseline "present 1 rank" "$P1" p1
P2=$(run_gp 2 p2)
printf 'granpack  present       1 rank  : %.4g particle-steps/s\n' "$P1"
printf 'granpack  present       2 ranks : %.4g particle-steps/s  (speed-up %s)\n' "$P2" "$(ratio "$P2" "$P1")"
fi

section checkpoints || exit 0

# Checkpoints: write and read times on 2 ranks, and the cost of a cadence.
ck_times() { # name, particles -> "write_s read_s"
  local name="$1" n="$2" dir="$TMP/$1"
  RUST_LOG=info mpirun -n 2 target/release/granpack run configs/default.toml --out "$dir" \
    --set particles.count="$n" --set run.max_steps=1 --set box.size="[$3, $3, $4]" 2>"$dir.log" >/dev/null
  local w r ck
  w=$(grep -o "written in [0-9.]*" "$dir.log" | tail -1 | awk '{print $3}')
  ck=$(ls "$dir"/checkpoint_*.h5 | tail -1)
  RUST_LOG=info mpirun -n 2 target/release/granpack restart "$ck" --out "$dir-r" --set run.max_steps=1 2>"$dir-r.log" >/dev/null
  r=$(grep -o "read in [0-9.]*" "$dir-r.log" | tail -1 | awk '{print $3}')
  echo "$w $r $(du -h "$ck" | cut -f1)"
}
read -r W R S <<<"$(ck_times ck4500 4500 1.0e-3 1.2e-3)"
echo "checkpoint, default scene (4500), 2 ranks : write ${W} s, read ${R} s, ${S}"
# 1e6 spheres at the default scene's initial volume fraction: box scaled by (1e6/4500)^(1/3).
read -r W R S <<<"$(ck_times ck1m 1000000 6.057e-3 7.268e-3)"
echo "checkpoint, 1e6 particles, 2 ranks       : write ${W} s, read ${R} s, ${S}"
# Cadence cost on a settling run: 60000 steps with and without a checkpoint every 6000.
C0=$(run_gp 2 cad0 --set run.max_steps=60000 --set run.checkpoint_interval=0)
C1=$(run_gp 2 cad1 --set run.max_steps=60000 --set run.checkpoint_interval=0 --set run.checkpoint_every=6000)
echo "settling run, 2 ranks, 10 checkpoints in 60000 steps: overhead $(python3 -c "print(f'{100*($C0/$C1-1):.2f}')") %"
echo "default cadence (run.checkpoint_interval = 1800 s): one write per 1800 s of run, i.e. write time / 1800 s"
