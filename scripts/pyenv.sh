# Sourced by the study scripts: a Python virtual environment with the packages of
# scripts/py/requirements.txt (from PyPI), created on first use. Sets $PY.
# GRANPACK_VENV chooses its folder (default out/venv, outside version control).
VENV="${GRANPACK_VENV:-$ROOT/out/venv}"
REQ="$ROOT/scripts/py/requirements.txt"
if [ ! -x "$VENV/bin/python" ] || ! cmp -s "$REQ" "$VENV/.requirements"; then
  echo "pyenv: setting up $VENV (numpy, scipy, matplotlib, h5py from PyPI)" >&2
  if ! python3 -m venv "$VENV" 2>/dev/null; then
    # Debian's python3 needs python3-venv for ensurepip.
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$VENV"
  fi
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$VENV/bin/python" -m pip install -q -r "$REQ"
  cp "$REQ" "$VENV/.requirements"
fi
PY="$VENV/bin/python"
export MPLBACKEND=Agg
