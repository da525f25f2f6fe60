#!/usr/bin/env bash
# Set-up, then the whole test suite (physics, engine, analysis, command line, MPI).
set -euo pipefail
source "$(dirname "$0")/env.sh"
"$ROOT/scripts/setup.sh"
cd "$ROOT"
cargo build --release --quiet
cargo test --release --quiet 2>&1
