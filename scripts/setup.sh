#!/usr/bin/env bash
# One-time (and idempotent) setup of everything ddt needs on a Debian 12 machine.
#
# Installs only what is missing:
#   - Debian packages: the rustc-web toolchain (the only compiler here with a wasm32 std source),
#     lld, Chromium + ChromeDriver (browser tests), pkg-config, g++, node/npm;
#   - the wasm32-unknown-unknown std, built once from rust-web-src and stamped with `rustc -vV`;
#   - the rustup link `debian-web` that rust-toolchain.toml selects;
#   - trunk and wasm-bindgen-cli (the latter at exactly the version in Cargo.lock);
#   - wasm-opt from npm's binaryen 132 and playwright-core (drives /usr/bin/chromium), in the
#     tools directory ($DDT_TOOLS, default /opt/ddt-tools);
#   - a Python venv ($DDT_TOOLS/venv) with numpy, maturin, pytest, gymnasium, Ray and rliable, and the
#     project's `ddt` package built from shared/python and installed there.
# A second run on a set-up machine changes nothing and takes a few seconds.
# Source scripts/env.sh afterwards (the ./ddt script does) to put the tools on PATH.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
# shellcheck source=scripts/env.sh
source "$here/env.sh"

TRUNK_VERSION="0.22.1"
BINARYEN_VERSION="132.0.0"
PLAYWRIGHT_VERSION="1.64.1"
APT_PACKAGES=(rustc-web cargo-web rust-web-src rust-web-llvm lld-22 rustfmt-web rust-web-clippy
  chromium chromium-driver pkg-config g++ nodejs npm postgresql)
WASM_STD_DIR="/usr/lib/rustlib/wasm32-unknown-unknown/lib"
WASM_STD_STAMP="/usr/lib/rustlib/wasm32-unknown-unknown/ddt-stamp.txt"

say() { printf '[setup] %s\n' "$*" >&2; }
die() {
  printf '[setup] ERROR: %s\n' "$*" >&2
  exit 1
}
need_root() {
  [ "$(id -u)" -eq 0 ] || die "$1 is missing and installing it needs root. Run 'sudo $0' once, or install it by hand."
}
registry_hint="Is there network access to the package registries (Debian, crates.io, npm)?"

# --- 1. Debian packages -------------------------------------------------------------------------
missing=()
for p in "${APT_PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    # nodejs/npm may come from elsewhere (nvm, a tarball): a working binary is enough.
    case "$p" in
      nodejs) command -v node >/dev/null && continue ;;
      npm) command -v npm >/dev/null && continue ;;
    esac
    missing+=("$p")
  fi
done
if [ "${#missing[@]}" -gt 0 ]; then
  command -v apt-get >/dev/null || die "apt-get not found: this script targets Debian 12. Missing packages: ${missing[*]}"
  need_root "Debian packages (${missing[*]})"
  say "installing Debian packages: ${missing[*]}"
  apt-get update -q >&2 || die "apt-get update failed. $registry_hint"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}" >&2 ||
    die "apt-get install ${missing[*]} failed. $registry_hint"
fi
[ -x /usr/bin/rustc ] || die "/usr/bin/rustc missing after installing rustc-web"

# --- 2. wasm32 std built from rust-web-src, for exactly this rustc ------------------------------
rustc_id="$(/usr/bin/rustc -vV)"
if [ ! -f "$WASM_STD_STAMP" ] || [ "$(cat "$WASM_STD_STAMP")" != "$rustc_id" ]; then
  need_root "the wasm32-unknown-unknown std"
  say "building the wasm32 std from /usr/lib/rustlib/src/rust (about a minute)"
  work="$(mktemp -d)"
  trap 'rm -rf "$work"' EXIT
  mkdir -p "$work/src"
  cat >"$work/Cargo.toml" <<'TOML'
[package]
name = "ddt_wasm_std_dummy"
version = "0.0.0"
edition = "2021"
[lib]
path = "src/lib.rs"
[profile.release]
opt-level = 3
TOML
  echo '#![no_std]' >"$work/src/lib.rs"
  (cd "$work" && RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 RUSTFLAGS="-Cembed-bitcode=yes" \
    CARGO_TARGET_DIR="$work/target" RUSTUP_TOOLCHAIN= /usr/bin/cargo build -q --release \
    --target wasm32-unknown-unknown -Zbuild-std=std,panic_abort,test >&2) ||
    die "building the wasm32 std failed (is rust-web-src installed at /usr/lib/rustlib/src/rust?)"
  rm -rf "$WASM_STD_DIR"
  mkdir -p "$WASM_STD_DIR"
  find "$work/target/wasm32-unknown-unknown/release/deps" -name 'lib*.rlib' \
    ! -name 'libddt_wasm_std_dummy*' -exec cp {} "$WASM_STD_DIR/" \;
  printf '%s' "$rustc_id" >"$WASM_STD_STAMP"
  rm -rf "$work"
  trap - EXIT
fi

# --- 3. rustup link for rust-toolchain.toml ------------------------------------------------------
if command -v rustup >/dev/null; then
  if ! rustup toolchain list | grep -q '^debian-web'; then
    say "linking the Debian toolchain into rustup as 'debian-web'"
    rustup toolchain link debian-web /usr
  fi
fi

# --- 4. trunk and wasm-bindgen-cli -------------------------------------------------------------
lock_version() { # the version of crate $1 in Cargo.lock
  awk -v n="$1" '$0 == "name = \"" n "\"" { getline; gsub(/version = |"/, ""); print; exit }' "$repo/Cargo.lock"
}
wb_version="$(lock_version wasm-bindgen)"
[ -n "$wb_version" ] || die "no wasm-bindgen entry in $repo/Cargo.lock"
cargo_install() { # name version extra-args...
  local name="$1" version="$2"
  shift 2
  say "cargo install $name $version (several minutes, once)"
  # Built with the Debian toolchain outside the repo (so rust-toolchain.toml does not apply);
  # LTO off and many codegen units halve the build time of these tools on 2 cores.
  # RUSTC and RUSTUP_TOOLCHAIN pinned: some dependencies ship their own rust-toolchain files.
  (cd / && RUSTC=/usr/bin/rustc RUSTDOC=/usr/bin/rustdoc RUSTUP_TOOLCHAIN=debian-web \
    CARGO_PROFILE_RELEASE_LTO=off CARGO_PROFILE_RELEASE_CODEGEN_UNITS=16 \
    /usr/bin/cargo install -q --root "$DDT_TOOLS/cargo" "$name" --version "$version" "$@" >&2) ||
    die "cargo install $name $version failed (see above). $registry_hint"
}
if [ "$("$DDT_TOOLS/cargo/bin/trunk" --version 2>/dev/null)" != "trunk $TRUNK_VERSION" ]; then
  mkdir -p "$DDT_TOOLS" 2>/dev/null || need_root "$DDT_TOOLS"
  cargo_install trunk "$TRUNK_VERSION" --locked --ignore-rust-version
fi
if [ "$("$DDT_TOOLS/cargo/bin/wasm-bindgen" --version 2>/dev/null)" != "wasm-bindgen $wb_version" ]; then
  mkdir -p "$DDT_TOOLS" 2>/dev/null || need_root "$DDT_TOOLS"
  # --locked fails for 0.2.130 (its lockfile names a yanked webpki-roots).
  cargo_install wasm-bindgen-cli "$wb_version"
fi

# --- 5. npm tools: wasm-opt (binaryen 132; Debian's 108 breaks wasm-bindgen output), playwright --
npm_tool() { # package version
  local dir="$DDT_TOOLS/npm"
  local have
  have="$(node -p "require('$dir/node_modules/$1/package.json').version" 2>/dev/null || true)"
  if [ "$have" != "$2" ]; then
    mkdir -p "$dir" 2>/dev/null || need_root "$dir"
    say "npm install $1@$2"
    npm install -s --no-audit --no-fund --prefix "$dir" "$1@$2" >&2 || die "npm install $1@$2 failed. $registry_hint"
  fi
}
npm_tool binaryen "$BINARYEN_VERSION"
npm_tool playwright-core "$PLAYWRIGHT_VERSION"

# --- 6. Python venv owned by the project: the `ddt` package and its tests ------------------------
# numpy (dataset example, Atari recorder), maturin (builds shared/python), pytest, gymnasium.
NUMPY_VERSION="2.4.6"
MATURIN_VERSION="1.16.0"
PYTEST_VERSION="9.2.0"
GYMNASIUM_VERSION="1.4.0"
venv="$DDT_TOOLS/venv"
if ! "$venv/bin/python" -c "import numpy, sys; sys.exit(numpy.__version__ != '$NUMPY_VERSION')" 2>/dev/null; then
  mkdir -p "$DDT_TOOLS" 2>/dev/null || need_root "$DDT_TOOLS"
  py="$(command -v python3 || true)"
  if [ -z "$py" ] || ! "$py" -m venv --help >/dev/null 2>&1; then
    need_root "python3-venv"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends python3-venv >&2 ||
      die "apt-get install python3-venv failed. $registry_hint"
    py=/usr/bin/python3
  fi
  say "creating $venv with numpy $NUMPY_VERSION"
  rm -rf "$venv"
  "$py" -m venv "$venv" >&2 || die "python3 -m venv $venv failed"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "numpy==$NUMPY_VERSION" >&2 ||
    die "pip install numpy==$NUMPY_VERSION failed. $registry_hint"
fi
if ! "$venv/bin/python" - "$MATURIN_VERSION" "$PYTEST_VERSION" "$GYMNASIUM_VERSION" 2>/dev/null <<'PY'
import sys
from importlib.metadata import version
sys.exit([version(p) for p in ("maturin", "pytest", "gymnasium")] != sys.argv[1:])
PY
then
  say "installing maturin $MATURIN_VERSION, pytest $PYTEST_VERSION, gymnasium $GYMNASIUM_VERSION into $venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "maturin==$MATURIN_VERSION" \
    "pytest==$PYTEST_VERSION" "gymnasium==$GYMNASIUM_VERSION" >&2 ||
    die "pip install maturin/pytest/gymnasium failed. $registry_hint"
fi
# Sweeps (`python -m ddt.sweep`): Ray core with its CLI and job server (`ray start`, `ray job
# submit`; a few hundred MB, about 2 minutes to install here), rliable for the report's reference
# statistics (its arch needs a pandas before 3), psutil for the local cluster's tests.
RAY_VERSION="2.61.0"
RLIABLE_VERSION="1.2.0"
ARCH_VERSION="7.2.0"
PANDAS_VERSION="2.3.3"
PSUTIL_VERSION="7.2.2"
if ! "$venv/bin/python" - "$RAY_VERSION" "$RLIABLE_VERSION" "$ARCH_VERSION" "$PANDAS_VERSION" "$PSUTIL_VERSION" 2>/dev/null <<'PY'
import sys
from importlib.metadata import version
sys.exit([version(p) for p in ("ray", "rliable", "arch", "pandas", "psutil")] != sys.argv[1:])
PY
then
  say "installing ray[default] $RAY_VERSION, rliable $RLIABLE_VERSION, psutil $PSUTIL_VERSION into $venv (a few minutes)"
  t0=$SECONDS
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "ray[default]==$RAY_VERSION" \
    "rliable==$RLIABLE_VERSION" "arch==$ARCH_VERSION" "pandas==$PANDAS_VERSION" "psutil==$PSUTIL_VERSION" >&2 ||
    die "pip install ray/rliable failed. $registry_hint"
  say "ray and rliable installed in $((SECONDS - t0)) s"
fi
# The `ddt` package (shared/python), rebuilt only when its sources or the Rust it binds changed.
bash "$here/build-python.sh" >&2 || die "building the ddt Python package failed (scripts/build-python.sh)"

# --- 7. check the result --------------------------------------------------------------------------
[ "$(wasm-opt --version 2>/dev/null | awk '{print $3}')" = "${BINARYEN_VERSION%%.*}" ] ||
  die "wasm-opt on PATH is not binaryen ${BINARYEN_VERSION%%.*}: $(command -v wasm-opt || echo none)"
[ -x /usr/bin/chromedriver ] || die "/usr/bin/chromedriver missing (package chromium-driver)"
say "ready: $(/usr/bin/rustc --version), trunk $TRUNK_VERSION, wasm-bindgen $wb_version, wasm-opt ${BINARYEN_VERSION%%.*}"
