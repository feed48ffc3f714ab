#!/usr/bin/env bash
# Installs what the Atari recorder (shared/python/python/ddt/record_atari.py) needs into the project's
# venv ($DDT_TOOLS/venv, made by scripts/setup.sh): PyPI's ale-py, which bundles the ROMs, and
# gymnasium. Idempotent: does nothing when the pinned versions are there. `./ddt test` runs it
# (the test command records a small Breakout pool for the label tab's browser test; it downloads
# ~10 MB from PyPI once); `./ddt demo` does not.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$repo/scripts/env.sh"
ALE_PY_VERSION="0.12.1"
GYMNASIUM_VERSION="1.4.0"
# numpy stays at setup.sh's pin (a different one makes setup.sh rebuild the venv).
NUMPY_VERSION="$(sed -n 's/^NUMPY_VERSION="\(.*\)"$/\1/p' "$repo/scripts/setup.sh")"
venv="$DDT_TOOLS/venv"
[ -x "$venv/bin/python" ] || bash "$repo/scripts/setup.sh"
if "$venv/bin/python" -c "
import sys, ale_py, gymnasium
sys.exit(ale_py.__version__ != '$ALE_PY_VERSION' or gymnasium.__version__ != '$GYMNASIUM_VERSION')" 2>/dev/null; then
  exit 0
fi
echo "setup-atari: installing ale-py $ALE_PY_VERSION and gymnasium $GYMNASIUM_VERSION into $venv" >&2
"$venv/bin/python" -m pip install -q --disable-pip-version-check \
  "ale-py==$ALE_PY_VERSION" "gymnasium==$GYMNASIUM_VERSION" "numpy==$NUMPY_VERSION" >&2 || {
  echo "setup-atari: pip install failed; it needs PyPI (or a mirror configured for pip)" >&2
  exit 1
}
