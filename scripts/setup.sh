#!/usr/bin/env bash
# Install the Debian packages granpack needs, if any is missing. Idempotent, and quiet
# when everything is there. Needs root (or sudo) only when something is missing.
set -euo pipefail
PKGS=(libopenmpi-dev openmpi-bin libhdf5-openmpi-dev libclang-dev pkg-config)
# LIGGGHTS is optional (benchmarks compare against it): GRANPACK_WITH_LIGGGHTS=1 adds it.
if [ "${GRANPACK_WITH_LIGGGHTS:-0}" = 1 ]; then PKGS+=(liggghts); fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "setup: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
command -v cargo >/dev/null || { echo "setup: cargo (Rust stable) is required: https://rustup.rs" >&2; exit 1; }
