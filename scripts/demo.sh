#!/usr/bin/env bash
# The main job: build the explorer and serve it on 127.0.0.1 with a reward tree loaded.
#   scripts/demo.sh [--no-train] [--port N]
# (Called by ./ddt demo after setup.)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/env.sh
port=8080
while [ $# -gt 0 ]; do
  case "$1" in
    --no-train) shift ;;
    --port) port="$2"; shift 2 ;;
    *) echo "demo: unknown option $1" >&2; exit 2 ;;
  esac
done
tree="trees/default.json"
echo "[demo] building the explorer (release, wasm-opt) ..."
(cd www && trunk build --release)
url="http://127.0.0.1:$port/?tree=$tree"
echo
echo "[demo] explorer: $url"
echo "[demo] (Ctrl-C stops the server)"
cd www && exec trunk serve --release --address 127.0.0.1 --port "$port" --no-autoreload
