#!/usr/bin/env bash
# The MuJoCo case of docs/rlhf.md: Hopper-v5 under SB3 PPO (one environment, one torch thread)
# for 1M agent steps, on its own reward (the ground truth) and through the loop with the oracle
# and the mistake teacher at 500 and 1000 labels, SEEDS seeds (default 3), JOBS runs at a time
# (default 2), from FIRST_SEED (default 0). Resumable: finished runs are skipped, interrupted ones continue from their last
# round. Then the table (return normalised by the ground-truth run at the same steps).
#
#   bash scripts/loop-mujoco.sh [OUT]     # OUT: runs/loop-mujoco
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
bash scripts/setup-sb3.sh
OUT=${1:-runs/loop-mujoco}
SEEDS=${SEEDS:-3}
FIRST_SEED=${FIRST_SEED:-0}
JOBS=${JOBS:-2}
PY=$DDT_TOOLS/venv/bin/python
mkdir -p "$OUT"
cells=()
for seed in $(seq "$FIRST_SEED" $((FIRST_SEED + SEEDS - 1))); do
    cells+=("ground-truth none 1000 $seed" "oracle-500 oracle 500 $seed" "oracle-1000 oracle 1000 $seed"
            "mistake-500 mistake 500 $seed" "mistake-1000 mistake 1000 $seed")
done
run_cell() {
    read -r name teacher budget seed <<<"$1"
    local dir=$OUT/$name/seed-$seed
    [ -f "$dir/finished" ] && return 0
    mkdir -p "$dir"
    local t0=$SECONDS
    "$PY" -m ddt.rlhf run --env Hopper-v5 --teacher "$teacher" --budget "$budget" --seed "$seed" \
        --out "$dir" >"$dir.log" 2>&1 || { echo "$name seed $seed failed: $dir.log" >&2; return 1; }
    echo "$((SECONDS - t0)) s" >"$dir/finished"
    echo "$name seed $seed: $((SECONDS - t0)) s"
}
export -f run_cell
export OUT PY
printf '%s\n' "${cells[@]}" | xargs -P "$JOBS" -I{} bash -c 'run_cell "$@"' _ {}
"$PY" -m ddt.rlhf report "$OUT"/oracle-500 "$OUT"/oracle-1000 "$OUT"/mistake-500 "$OUT"/mistake-1000 \
    --ground-truth "$OUT"/ground-truth
