#!/usr/bin/env bash
# Builds the `ddt` Python package (shared/python: pyo3 + rust-numpy, an abi3 wheel) with maturin
# and installs it into the project's venv ($DDT_TOOLS/venv, made by scripts/setup.sh).
# Idempotent: skipped when the installed package was built from the same sources (a hash of the
# Rust it binds, its Python files and Cargo.lock, kept in the venv). --force rebuilds anyway.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$repo/scripts/env.sh"
venv="$DDT_TOOLS/venv"
[ -x "$venv/bin/maturin" ] || { echo "build-python: $venv has no maturin; run scripts/setup.sh" >&2; exit 1; }
cd "$repo"
hash=$(find shared/src shared/learn/src shared/python/src shared/python/python \
  shared/Cargo.toml shared/learn/Cargo.toml shared/python/Cargo.toml shared/python/pyproject.toml \
  Cargo.toml Cargo.lock -type f ! -name '*.pyc' | LC_ALL=C sort | xargs sha256sum | sha256sum | cut -c1-64)
stamp="$venv/ddt-package.sha256"
if [ "${1:-}" != "--force" ] && [ "$(cat "$stamp" 2>/dev/null)" = "$hash" ] &&
  "$venv/bin/python" -c "import ddt" 2>/dev/null; then
  exit 0
fi
target="${CARGO_TARGET_DIR:-$repo/target}"
wheels="$target/wheels-ddt"
rm -rf "$wheels"
echo "build-python: building the ddt wheel (maturin, release; a minute or two the first time)" >&2
"$venv/bin/maturin" build --release --locked --quiet -m shared/python/Cargo.toml \
  -i "$venv/bin/python" -o "$wheels" >&2
"$venv/bin/python" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps \
  "$wheels"/ddt-*.whl >&2
echo "$hash" >"$stamp"
echo "build-python: installed $(ls "$wheels"/ddt-*.whl | xargs -n1 basename) into $venv" >&2
