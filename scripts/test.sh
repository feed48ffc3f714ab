#!/usr/bin/env bash
# Every check, in order; stops at the first failing step and exits non-zero.
# Ends with one summary line over all test runners: "ddt test: N passed, M failed, K skipped".
# A skipped test fails its step (a test that never runs proves nothing), unless
# DDT_ALLOW_SKIPS=1 is set: for a machine that lacks an optional part on purpose. Tests that
# cargo lists as ignored are the benchmarks (run by scripts/bench-*.sh), counted apart.
set -uo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
target="${CARGO_TARGET_DIR:-$repo/target}"
logs="$target/test-logs"
mkdir -p "$logs"
passed=0
failed=0
skipped=0
ignored=0
start=$SECONDS

sum_of() { # the sum of the counts "<n> $1" in log $2
  grep -Eo "[0-9]+ $1" "$2" | awk '{s += $1} END {print s + 0}'
}
summary() { # the closing line; $1 the failures to report
  printf '\nddt test: %s passed, %s failed, %s skipped (%s ignored: benchmarks) (%ss)\n' \
    "$passed" "$1" "$skipped" "$ignored" $((SECONDS - start))
}
step() { # name, then the command
  local name="$1" log p f s i ok=1
  shift
  log="$logs/$(echo "$name" | tr ' /' '__').log"
  printf '\n=== %s\n' "$name"
  local t0=$SECONDS
  "$@" 2>&1 | tee "$log" || ok=0
  p=$(sum_of passed "$log")
  f=$(sum_of failed "$log")
  s=$(sum_of skipped "$log")
  i=$(sum_of ignored "$log")
  passed=$((passed + p))
  failed=$((failed + f))
  skipped=$((skipped + s))
  ignored=$((ignored + i))
  if [ "$ok" -eq 1 ] && [ "$s" -gt 0 ] && [ "${DDT_ALLOW_SKIPS:-0}" != 1 ]; then
    printf '=== %s: %s skipped; a skip fails the test command (DDT_ALLOW_SKIPS=1 allows it)\n' "$name" "$s"
    ok=0
  fi
  if [ "$ok" -eq 1 ]; then
    printf '=== %s: ok (%ss)\n' "$name" $((SECONDS - t0))
  else
    printf '=== %s: FAILED (%ss); log: %s\n' "$name" $((SECONDS - t0)) "$log"
    summary "$((failed > 0 ? failed : 1))"
    exit 1
  fi
}

step "fmt" cargo fmt --all -- --check
step "docs: every relative link and cited source path exists" python3 scripts/check_docs.py
# burn is an opt-in feature of ddt-train: the tests build it (the autodiff references every
# hand-derived gradient is checked against), and the default build is linted on its own.
step "clippy (with burn)" cargo clippy --workspace --all-targets --features ddt-train/burn --locked -- -D warnings
step "clippy: ddt-train's default build (no burn)" cargo clippy -p ddt-train --all-targets --locked -- -D warnings
step "native tests (ddt-train with burn)" cargo test --workspace --features ddt-train/burn --locked
step "PostgreSQL: the label service's storage, API and kill tests on a throwaway server" bash scripts/test-postgres.sh
step "python package (pytest; the ddt-train of the native tests is the reference)" \
  env DDT_TRAIN="$target/debug/ddt-train" "$DDT_TOOLS/venv/bin/python" -m pytest -q -rs -p no:cacheprovider shared/python/tests
step "ddt-train with burn's wgpu backend (type check; no GPU needed)" cargo check -p ddt-train --features wgpu --locked
step "wasm32 check of ddt-core and ddt-learn" cargo check -p ddt-core -p ddt-learn --target wasm32-unknown-unknown --locked
step "wasm tests ddt-core (headless Chromium, release: the Atari shared-convolution guard)" cargo test --release -p ddt-core --target wasm32-unknown-unknown --locked -- --nocapture
step "wasm tests ddt-learn (headless Chromium: training follows the native trajectory)" cargo test -p ddt-learn --target wasm32-unknown-unknown --locked -- --nocapture
step "wasm tests ddt-viewer (headless Chromium)" cargo test -p ddt-viewer --target wasm32-unknown-unknown --locked
step "trunk build --release" bash -c 'cd www && trunk build --release'
wasm=$(ls -S www/dist/*_bg.wasm | head -1)
echo "release wasm after wasm-opt: $wasm, $(stat -c %s "$wasm") bytes"
step "browser smoke test" node tests/browser/smoke.mjs www/dist "$target/screenshots"
step "browser test: deep trees (depth 6 to 12; navigation and the shared view)" node tests/browser/deep.mjs www/dist "$target/screenshots"
step "browser test: the label tab (100 CartPole labels by key, reload, download, native training)" node tests/browser/label.mjs www/dist "$target/screenshots"
step "browser test: the label service (3 people, overlap 2, one offline, the service SIGKILLed and restarted)" node tests/browser/service.mjs www/dist "$target/screenshots"
step "browser test: the RLHF loop taught from a browser through the label service (two rounds, one invite)" node tests/browser/loop_service.mjs www/dist "$target/screenshots"
step "browser test: an RLHF loop's rounds (?loop=, the [ and ] keys, the slider, the input kept)" node tests/browser/loop.mjs www/dist "$target/screenshots"
# A small Breakout pool (48 pairs, 24 to label; recorded once per target dir: about 45 s) for the label tab's
# Atari path: frame stacks are the heavy case for the page between frames.
atari_pool="$target/label-pools/breakout-48.safetensors"
atari_pool_made() {
  [ -f "$atari_pool" ] && return 0
  mkdir -p "$(dirname "$atari_pool")"
  "$DDT_TOOLS/venv/bin/python" -m ddt.record_atari breakout --pairs 48 --demos 8 --max-steps 200 \
    --out "$atari_pool.full.safetensors" &&
    "$target/debug/ddt-train" data compact "$atari_pool.full.safetensors" --out "$atari_pool" &&
    rm -f "$atari_pool.full.safetensors"
}
step "Atari label pool (record_atari.py, once per target dir)" atari_pool_made
step "browser test: the label tab on an Atari pool (20 labels; frame gaps while its tree trains)" node tests/browser/label_atari.mjs "$atari_pool" www/dist "$target/screenshots"

echo "screenshots: $target/screenshots"
summary "$failed"
[ "$failed" -eq 0 ]
