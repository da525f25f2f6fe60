#!/usr/bin/env bash
# Two builds compared on this noisy machine (not a test): both run at the same time, one
# per core, cores swapped between repetitions, so that the host's drift hits both alike;
# prints each pair's rates and the ratio B/A. How docs/performance.md's "what each change
# bought" figures were taken.
#   scripts/pair_builds.sh BIN_A BIN_B CHECKPOINT TO_STEP [REPS]
#   scripts/pair_builds.sh BIN_A BIN_B SCENE.toml STEPS [REPS [--set KEY=VALUE ...]]
# e.g. a restart of a settled bed for 3000 steps:
#   scripts/pair_builds.sh old/granpack target/release/granpack out/x/checkpoint_0000150000.h5 153000 4
# PAIR_RANKS=2: each build on 2 ranks (both cores), the two one after the other, their order
# swapped between repetitions.
# or one rank's slab of the 10^6 bed, 1000 steps of pouring:
#   scripts/pair_builds.sh old/granpack target/release/granpack configs/large.toml 1000 4 \
#     --set particles.count=500000 --set "box.size=[3.0285e-3, 6.057e-3, 7.268e-3]"
set -euo pipefail
shopt -s inherit_errexit
source "$(dirname "$0")/env.sh"
A="${1:?usage: scripts/pair_builds.sh BIN_A BIN_B CHECKPOINT TO_STEP [REPS]}"
B="${2:?}" CK="${3:?}" TO="${4:?}" REPS="${5:-4}"
shift $(($# < 5 ? $# : 5))
EXTRA=("$@")
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
RANKS="${PAIR_RANKS:-1}"
run() { # core binary out
  local how=(restart "$CK")
  case "$CK" in *.toml) how=(run "$CK" --set run.checkpoint_interval=0) ;; esac
  local launch=(taskset -c "$1")
  [ "$RANKS" -gt 1 ] && launch=(mpirun -n "$RANKS")
  RUST_LOG=error "${launch[@]}" "$2" "${how[@]}" --out "$3" --overwrite \
    --set run.max_steps="$TO" --set run.stop_at_equilibrium=false "${EXTRA[@]}" >/dev/null </dev/null
}
rate() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['particle_steps_per_second'])" "$1/stats.json"; }
for r in $(seq "$REPS"); do
  ca=$((r % 2)) cb=$((1 - r % 2))
  if [ "$RANKS" -gt 1 ]; then
    if [ "$ca" = 0 ]; then run 0 "$A" "$TMP/a"; run 0 "$B" "$TMP/b"
    else run 0 "$B" "$TMP/b"; run 0 "$A" "$TMP/a"; fi
  else
    run "$ca" "$A" "$TMP/a" &
    pa=$!
    run "$cb" "$B" "$TMP/b" &
    pb=$!
    wait "$pa" "$pb"
  fi
  python3 -c "a, b = $(rate "$TMP/a"), $(rate "$TMP/b"); print(f'A {a:.4g}  B {b:.4g}  B/A {b / a:.3f}')"
done
