#!/usr/bin/env python3
"""An outside check of ddt's CartPole RL results: Stable-Baselines3's PPO beside ddt-train's
Rust PPO, at the paper's settings, on the fixed-horizon CartPole started at the track's edge.

    bash scripts/setup-sb3.sh                      # stable-baselines3 + torch into the venv, once
    cargo build --release -p ddt-train
    PY=$DDT_TOOLS/venv/bin/python
    taskset -c 0 $PY shared/python/examples/sb3_cartpole.py run --impl sb3  --out docs/python/sb3-cartpole &
    taskset -c 1 $PY shared/python/examples/sb3_cartpole.py run --impl rust --out docs/python/sb3-cartpole
    $PY shared/python/examples/sb3_cartpole.py report --out docs/python/sb3-cartpole   # the table

Rewards: the ground truth, the soft reward of www/trees/cartpole.json (its pole leans inwards at
the edge) and of www/trees/cartpole-data1.json (leans outwards). Each cell (implementation x
reward) trains ``--seeds`` policies for 500k steps (5 envs, n_steps 2048, batch 1024, 20 epochs,
lr 1e-3, gamma 0.98, GAE 0.8, clip 0.2, entropy 0, value coefficient 0.5, gradient norm 0.5,
64x64 tanh actor and critic, one torch thread) and evaluates each on 100 episodes with
deterministic actions, on the true return (states on the track with the pole within 12 degrees,
of 200). Cells are written as they finish (``cells/*.json``) and skipped when present, so an
interrupted run resumes.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]
REWARDS = {
    "true": None,
    "cartpole (leans in)": "www/trees/cartpole.json",
    "cartpole-data1 (leans out)": "www/trees/cartpole-data1.json",
}
STEPS = 500_000


def slug(reward):
    return reward.split(" ")[0]


def sb3_seed(reward, tree, seed, steps, episodes):
    """One SB3 PPO run: (true returns of the evaluation episodes, training seconds)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    import ddt
    import ddt.gym
    import ddt.sb3

    torch.set_num_threads(1)
    venv = DummyVecEnv([lambda: ddt.gym.FixedHorizonCartPole(start="out") for _ in range(5)])
    if tree is not None:
        venv = ddt.sb3.RewardModelVecEnv(venv, ddt.load(REPO / tree))
    model = PPO("MlpPolicy", venv, n_steps=2048, batch_size=1024, n_epochs=20, learning_rate=1e-3,
                gamma=0.98, gae_lambda=0.8, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
                max_grad_norm=0.5, seed=seed, device="cpu",
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh))
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - t0
    env = ddt.gym.FixedHorizonCartPole(start="out")
    returns = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=1_000_000 + 1000 * seed + ep)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, _ = env.step(int(action))
            total, done = total + r, terminated or truncated
        returns.append(total)
    return returns, seconds


def run_sb3(reward, tree, seeds, steps, episodes):
    runs = []
    for seed in range(seeds):
        returns, seconds = sb3_seed(reward, tree, seed, steps, episodes)
        print(f"sb3 {reward} seed {seed}: {seconds:.1f} s, mean true return {np.mean(returns):.1f}",
              file=sys.stderr, flush=True)
        runs.append({"seed": seed, "returns": returns, "seconds": seconds})
    return runs


def run_rust(reward, tree, seeds, steps, episodes, ddt_train):
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rl.json"
        cmd = [ddt_train, "--threads", "1", "rl", "cartpole", "--start", "out", "--seeds", str(seeds),
               "--episodes", str(episodes), "--steps", str(steps), "--out", str(out)]
        cmd += ["--reward", "true"] if tree is None else ["--reward", "soft", "--model", str(REPO / tree)]
        print("rust:", " ".join(cmd), file=sys.stderr, flush=True)
        subprocess.run(cmd, check=True)
        runs = json.loads(out.read_text())["runs"]
    return [{"seed": r["seed"], "returns": r["returns"], "seconds": r["seconds"]} for r in runs]


def run(a):
    cells = Path(a.out) / "cells"
    cells.mkdir(parents=True, exist_ok=True)
    for reward, tree in REWARDS.items():
        path = cells / f"{a.impl}__{slug(reward)}.json"
        if path.exists():
            print(f"{path}: done, skipped", file=sys.stderr)
            continue
        t0 = time.time()
        if a.impl == "sb3":
            runs = run_sb3(reward, tree, a.seeds, a.steps, a.episodes)
        else:
            runs = run_rust(reward, tree, a.seeds, a.steps, a.episodes, a.ddt_train)
        cell = {"impl": a.impl, "reward": reward, "tree": tree, "steps": a.steps, "episodes": a.episodes,
                "runs": runs, "cell_seconds": time.time() - t0, "versions": versions(a.impl)}
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(cell, indent=1))
        tmp.replace(path)  # a finished cell or none: never half a file
        print(f"{path}: written ({cell['cell_seconds']:.0f} s)", file=sys.stderr, flush=True)


def versions(impl):
    if impl == "rust":
        return {"ddt-train": "PPO in trainer/src/rl/ppo.rs"}
    from importlib.metadata import version
    return {p: version(p) for p in ("stable-baselines3", "torch", "gymnasium")}


def stats(returns):
    r = np.sort(np.asarray(returns, float))
    q = len(r) // 4
    return r.mean(), r.std(), r[q:len(r) - q].mean()


def report(a):
    cells = {}
    for p in sorted((Path(a.out) / "cells").glob("*.json")):
        c = json.loads(p.read_text())
        cells[(c["impl"], c["reward"])] = c
    lines = ["| reward | implementation | seeds | true return mean (std), IQM | per-seed means | "
             "seconds per 500k-step run (one core) |", "|---|---|---|---|---|---|"]
    for reward in REWARDS:
        for impl, name in (("sb3", "Stable-Baselines3 PPO"), ("rust", "ddt-train PPO (Rust)")):
            c = cells.get((impl, reward))
            if c is None:
                lines.append(f"| {reward} | {name} | - | not run | | |")
                continue
            allr = [x for r in c["runs"] for x in r["returns"]]
            m, s, iqm = stats(allr)
            per = ", ".join(f"{np.mean(r['returns']):.1f}" for r in c["runs"])
            secs = [r["seconds"] for r in c["runs"]]
            lines.append(f"| {reward} | {name} | {len(c['runs'])} | {m:.1f} ({s:.1f}), {iqm:.1f} | {per} | "
                         f"{np.mean(secs):.1f} ({min(secs):.1f}-{max(secs):.1f}) |")
    print("\n".join(lines))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("--impl", choices=["sb3", "rust"], required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--seeds", type=int, default=3)
    r.add_argument("--steps", type=int, default=STEPS)
    r.add_argument("--episodes", type=int, default=100)
    target = os.environ.get("CARGO_TARGET_DIR", str(REPO / "target"))
    r.add_argument("--ddt-train", default=os.path.join(target, "release", "ddt-train"))
    t = sub.add_parser("report")
    t.add_argument("--out", required=True)
    a = p.parse_args()
    run(a) if a.command == "run" else report(a)


if __name__ == "__main__":
    main()
