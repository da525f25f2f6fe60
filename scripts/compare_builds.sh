#!/usr/bin/env bash
# Bit-identity of two builds (not a test): the default scene with both presets, settled to
# equilibrium, on 1 and 2 ranks, by each build; final.h5 compared dataset by dataset, bit
# for bit (scripts/py/same_bed.py; the `config` attribute is left out, it spells every key
# of the config file). Exit 1 at the first difference.
#   scripts/compare_builds.sh OLD_BINARY [NEW_BINARY] [--quick]
# NEW_BINARY defaults to this build; --quick: 600 spheres, 20000 steps. OLD_CONFIG: the
# scene file the old build reads (default configs/default.toml; an older build may not know
# keys the file has gained: pass it the file of its own revision).
set -euo pipefail
source "$(dirname "$0")/env.sh"
OLD="${1:?usage: scripts/compare_builds.sh OLD_BINARY [NEW_BINARY] [--quick]}"; shift
NEW="$ROOT/target/release/granpack"
QUICK=()
for a in "$@"; do
  case "$a" in
    --quick) QUICK=(--set particles.count=600 --set run.max_steps=20000 --set run.stop_at_equilibrium=false) ;;
    *) NEW="$a" ;;
  esac
done
source "$ROOT/scripts/pyenv.sh"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
for model in present hertz_history; do
  for ranks in 1 2; do
    for which in old new; do
      bin="$OLD" cfg="${OLD_CONFIG:-$ROOT/configs/default.toml}"
      [ "$which" = new ] && bin="$NEW" cfg="$ROOT/configs/default.toml"
      RUST_LOG=warn mpirun -n "$ranks" "$bin" run "$cfg" --out "$TMP/$model-$ranks-$which" \
        --set contact.model="$model" "${QUICK[@]}" >/dev/null </dev/null
    done
    printf '%-13s %d rank(s): ' "$model" "$ranks"
    "$PY" "$ROOT/scripts/py/same_bed.py" "$TMP/$model-$ranks-old/final.h5" "$TMP/$model-$ranks-new/final.h5"
  done
done
