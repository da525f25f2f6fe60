#!/usr/bin/env bash
# The paper's whole study: its 18 cases (configs/paper/, 3 seeds each, 5 for the 50 µm
# monosized cases), the control runs that explain the differences from the paper, and
# the report docs/paper/ (README.md with Tables 2-3, figures for Figs 1-10).
#
#   scripts/paper.sh [--ranks N] [--jobs J] [--only PATTERN] [--quick] [--no-report]
#
#   --ranks N     MPI ranks per run (default 2); results do not depend on it
#   --jobs J      runs at the same time (default 1); ranks x jobs should not exceed cores
#   --only PAT    only runs whose name matches the extended regex PAT (e.g. 'mono50')
#   --quick       300 particles in a box scaled to the same fill, 20000 steps, two cases,
#                 one control and a chain of two holds, report into
#                 out/paper-quick/report (CI runs this so the pipeline cannot rot)
#   --no-report   run only
#
# Finished runs (final.h5 + stats.json) are skipped; a run with checkpoints but no
# results (interrupted) continues from its newest checkpoint. Runs go to out/paper/runs
# (GRANPACK_PAPER_OUT to change). Every run prints one progress line. GRANPACK_BIN runs a
# given binary instead of building one.
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$ROOT/scripts/setup.sh"
cd "$ROOT"

RANKS=2 JOBS=1 ONLY="" QUICK=0 REPORT=1
while [ $# -gt 0 ]; do
  case "$1" in
    --ranks) RANKS="$2"; shift 2 ;;
    --jobs) JOBS="$2"; shift 2 ;;
    --only) ONLY="$2"; shift 2 ;;
    --quick) QUICK=1; shift ;;
    --no-report) REPORT=0; shift ;;
    -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
    *) echo "paper.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done

# GRANPACK_BIN: a fixed binary for a long study (rebuilding the tree then does not touch it).
if [ -z "${GRANPACK_BIN:-}" ]; then cargo build --release --quiet; fi
BIN="${GRANPACK_BIN:-$ROOT/target/release/granpack}"
if [ "$QUICK" = 1 ]; then
  OUT="${GRANPACK_PAPER_OUT:-$ROOT/out/paper-quick}"
  DOCS="$OUT/report"
  # 300 particles at the paper's fill: the box scaled by (300/4500)^(1/3).
  QUICK_SETS=(--set particles.count=300 --set "box.size=[4.05e-4, 4.05e-4, 4.86e-4]"
              --set run.max_steps=20000 --set run.stop_at_equilibrium=false --set run.checkpoint_every=5000)
else
  OUT="${GRANPACK_PAPER_OUT:-$ROOT/out/paper}"
  DOCS="$ROOT/docs/paper"
  QUICK_SETS=()
fi
RUNS="$OUT/runs"
mkdir -p "$RUNS"

# ---- the plan: one line per run, "name|config|kind|--set args" ----------------------
# kind "run": from the initial state; "hold:PARENT:K": continue PARENT's settled bed for
# K times its settling time (restart with stop_at_equilibrium = false).
SEEDS=(20140103 20140104 20140105)
MORE_SEEDS=(20140106 20140107)
plan() {
  local cfg name seeds s
  for cfg in configs/paper/*_*.toml; do
    name=$(basename "$cfg" .toml)
    seeds=("${SEEDS[@]}")
    case "$name" in mono50_*) seeds+=("${MORE_SEEDS[@]}") ;; esac
    for s in "${seeds[@]}"; do echo "$name/seed-$s|$cfg|run|--set run.seed=$s"; done
  done
  # Controls on the 50 µm monosized cases: one switch each (docs/paper/README.md).
  local P=configs/paper/mono50_present.toml H=configs/paper/mono50_hertz_history.toml
  for s in "${SEEDS[@]}"; do
    echo "control/present_no_vdw/seed-$s|$P|run|--set run.seed=$s --set contact.van_der_waals=false"
    echo "control/present_no_rolling/seed-$s|$P|run|--set run.seed=$s --set contact.rolling_friction=false"
    echo "control/present_no_tangential/seed-$s|$P|run|--set run.seed=$s --set contact.tangential=false"
    echo "control/present_clipped/seed-$s|$P|run|--set run.seed=$s --set contact.clip_normal_force=true"
    echo "control/present_no_cohesion/seed-$s|$P|run|--set run.seed=$s --set contact.van_der_waals=false --set contact.clip_normal_force=true"
    echo "control/present_explicit/seed-$s|$P|run|--set run.seed=$s --set contact.damping_integration=explicit"
    # A quarter of the paper's dt keeps every dashpot below the limiter (max dt·Σc/m < 0.5);
    # the equilibrium hold is kept at the same time (4 x the steps).
    echo "control/present_explicit_dt5e-8/seed-$s|$P|run|--set run.seed=$s --set contact.damping_integration=explicit --set run.dt=5e-8 --set run.max_steps=2000000 --set equilibrium.hold_steps=40000"
    # A tenth of the paper's damping time: ζ 1.73 -> 0.17, collisions rebound (granpack collide:
    # e = 0.42 at 0.01 m/s, 0.26 at 0.1 m/s; none at the paper's γ).
    echo "control/present_damping_2e-6/seed-$s|$P|run|--set run.seed=$s --set material.damping_time=2e-6"
    # The damping ratio of Hertz History's contacts (ζ 0.015 at the bottom-bed overlap:
    # γ = 1.7e-7 s), alone and with cohesion and rolling friction off as well: what is
    # left of the difference from Hertz History is then the tangential law.
    echo "control/present_damping_1.7e-7/seed-$s|$P|run|--set run.seed=$s --set material.damping_time=1.7e-7"
    echo "control/present_like_hh/seed-$s|$P|run|--set run.seed=$s --set material.damping_time=1.7e-7 --set contact.van_der_waals=false --set contact.clip_normal_force=true --set contact.rolling_friction=false"
    echo "control/hh_no_tangential/seed-$s|$H|run|--set run.seed=$s --set contact.tangential=false"
    echo "control/hh_clipped/seed-$s|$H|run|--set run.seed=$s --set contact.clip_normal_force=true"
    echo "control/hh_lever_r_minus_half_overlap/seed-$s|$H|run|--set run.seed=$s --set contact.lever_arm=r_minus_half_overlap"
    # The Gaussian cases with a wider truncation (d̄ ± 3σ: 5–95 µm instead of 20–80 µm).
    echo "control/gauss50_hh_truncated_3sigma/seed-$s|configs/paper/gauss50_hertz_history.toml|run|--set run.seed=$s --set particles.truncation_sigmas=3.0"
  done
  # Settling time: the settled beds held on for 1, 3 and 6 more times their settling
  # time (1, 4 and 10 times in all).
  local m
  for m in present hertz_history; do
    echo "hold/${m}_x1|mono50_$m/seed-${SEEDS[0]}|hold:mono50_$m/seed-${SEEDS[0]}:1|"
    echo "hold/${m}_x3|mono50_$m/seed-${SEEDS[0]}|hold:hold/${m}_x1:3|"
    echo "hold/${m}_x6|mono50_$m/seed-${SEEDS[0]}|hold:hold/${m}_x3:6|"
  done
}
quick_plan() {
  local s
  for s in 1 2; do
    echo "mono50_present/seed-$s|configs/paper/mono50_present.toml|run|--set run.seed=$s"
    echo "mono50_hertz_history/seed-$s|configs/paper/mono50_hertz_history.toml|run|--set run.seed=$s"
    echo "control/present_no_vdw/seed-$s|configs/paper/mono50_present.toml|run|--set run.seed=$s --set contact.van_der_waals=false"
  done
  echo "hold/present_x1|mono50_present/seed-1|hold:mono50_present/seed-1:1|"
  echo "hold/present_x3|mono50_present/seed-1|hold:hold/present_x1:3|"
}

mapfile -t LINES < <(if [ "$QUICK" = 1 ]; then quick_plan; else plan; fi)
if [ -n "$ONLY" ]; then
  mapfile -t LINES < <(printf '%s\n' "${LINES[@]}" | grep -E "^[^|]*($ONLY)" || true)
fi
TOTAL=${#LINES[@]}
echo "paper.sh: $TOTAL runs, $RANKS ranks each, $JOBS at a time, into $RUNS"

newest_checkpoint() { { ls "$1"/checkpoint_*.h5 2>/dev/null || true; } | sort | tail -1; }
done_run() { [ -f "$1/final.h5" ] && [ -f "$1/stats.json" ]; }
summary() { # dir -> "porosity core X, CN core Y, N steps"
  python3 -c "import json,sys; d=json.load(open(sys.argv[1]+'/stats.json')); print(f\"porosity core {d['porosity_core']:.4f}, CN core {d['coordination_number_core']:.3f}, {d['steps']} steps\")" "$1"
}

run_one() { # index line
  local idx="$1" name cfg kind sets dir ck t0 how parent mult eq target
  IFS='|' read -r name cfg kind sets <<<"$2"
  dir="$RUNS/$name"
  local tag; tag=$(printf '[%3d/%d] %s' "$idx" "$TOTAL" "$name")
  if done_run "$dir"; then echo "$tag: finished earlier ($(summary "$dir"))"; return 0; fi
  mkdir -p "$dir"
  t0=$(date +%s)
  ck=$(newest_checkpoint "$dir")
  # shellcheck disable=SC2206
  local extra=($sets)
  # --bind-to none: OpenMPI binds a small job's ranks to the first cores, so jobs side by
  # side would all share core 0.
  local mpi=(mpirun --bind-to none -n "$RANKS" "$BIN")
  if [ -n "$ck" ]; then
    how="continued from $(basename "$ck")"
    RUST_LOG=warn "${mpi[@]}" restart "$ck" --out "$dir" >"$dir/log.txt" 2>&1 || { echo "$tag: FAILED (see $dir/log.txt)"; return 1; }
  elif [ "$kind" = run ]; then
    how="ran"
    RUST_LOG=warn "${mpi[@]}" run "$cfg" --out "$dir" --overwrite "${extra[@]}" "${QUICK_SETS[@]}" >"$dir/log.txt" 2>&1 || { echo "$tag: FAILED (see $dir/log.txt)"; return 1; }
  else
    IFS=':' read -r _ parent mult <<<"$kind"
    if ! done_run "$RUNS/$parent"; then echo "$tag: waits for $parent, which is not finished"; return 1; fi
    # Settling time: the step of the first equilibrium of the case this chain holds.
    eq=$(python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(d['equilibrium'].get('step') or d['steps'])" "$RUNS/$cfg/stats.json")
    local pstep; pstep=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['steps'])" "$RUNS/$parent/stats.json")
    target=$((pstep + mult * eq))
    how="held from step $pstep to $target"
    RUST_LOG=warn "${mpi[@]}" restart "$(newest_checkpoint "$RUNS/$parent")" --out "$dir" \
      --set run.stop_at_equilibrium=false --set run.max_steps="$target" --set run.checkpoint_every=0 \
      --set run.log_every=$((eq / 10 > 1000 ? eq / 10 : 1000)) >"$dir/log.txt" 2>&1 || { echo "$tag: FAILED (see $dir/log.txt)"; return 1; }
  fi
  echo "$tag: $how in $(( $(date +%s) - t0 )) s ($(summary "$dir"))"
}

# Runs of the plan in order, at most $JOBS at a time. Hold runs wait for their parents:
# they run after all others, each chain (one model's x1, x3, x6) in order, the chains side
# by side.
FAILED=0
throttle() { while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || FAILED=1; done; }
i=0
declare -A CHAINS=()
for line in "${LINES[@]}"; do
  i=$((i + 1))
  case "$line" in
    *"|hold:"*) chain=${line%%_x*}; CHAINS[$chain]+="$i"$'\t'"$line"$'\n' ;;
    *) throttle; run_one "$i" "$line" & ;;
  esac
done
while [ "$(jobs -rp | wc -l)" -gt 0 ]; do wait -n || FAILED=1; done
for chain in "${!CHAINS[@]}"; do
  throttle
  (
    while IFS=$'\t' read -r idx line; do
      [ -n "$line" ] || continue
      # </dev/null: mpirun forwards stdin to rank 0 and would eat the rest of the chain.
      run_one "$idx" "$line" </dev/null || exit 1
    done <<<"${CHAINS[$chain]}"
  ) &
done
while [ "$(jobs -rp | wc -l)" -gt 0 ]; do wait -n || FAILED=1; done
[ "$FAILED" = 0 ] || echo "paper.sh: some runs failed; the report covers the finished ones" >&2

if [ "$REPORT" = 1 ]; then
  source "$ROOT/scripts/pyenv.sh"
  "$PY" "$ROOT/scripts/py/paper_report.py" --runs "$RUNS" --out "$DOCS" \
    --template "$ROOT/scripts/py/paper_template.md" $([ "$QUICK" = 1 ] && echo --quick)
  echo "paper.sh: report in $DOCS"
fi
exit "$FAILED"
