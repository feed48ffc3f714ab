#!/usr/bin/env python3
"""BeamRider stacks at three kinds of moments, as JSON states for `ddt-train inspect --state`:

    $DDT_TOOLS/venv/bin/python shared/python/examples/beamrider_events.py OUT_DIR
    ddt-train inspect www/trees/atari-beamrider-nopenalty.json --state OUT_DIR/kill-0.json

- kill: the playfield flashes for 1-2 steps right after a +44 reward (an enemy destroyed);
- death: the playfield flashes every other step for ~9 steps (the player's ship destroyed; the
  life counter drops ~50 steps later);
- plain: ordinary play, no flash in the last 5 steps.
Random play, seeds 0-3, 1500 steps each, preprocessed as record_atari.py does (ddt.atari); at most 6
stacks of each kind. Used in trainer/ATARI.md to check what the trees' traces suggest.
"""
import json, os, sys
import numpy as np
import gymnasium as gym, ale_py
from ddt.atari import preprocess_frame  # the recorder's preprocessing (score area masked)
gym.register_envs(ale_py)
env = gym.make("ALE/BeamRider-v5", obs_type="grayscale", frameskip=4, repeat_action_probability=0.0)
out = sys.argv[1]
os.makedirs(out, exist_ok=True)
picked = {"kill": [], "death": [], "plain": []}
for seed in range(4):
    obs, info = env.reset(seed=seed); rng = np.random.default_rng(seed)
    frames, bright, rewards = [], [], []
    for t in range(1500):
        frames.append(preprocess_frame("beamrider", obs)); bright.append(obs[45:158].mean() > 100)
        obs, r, te, tr, info = env.step(int(rng.integers(9)))
        rewards.append(r)
        if te or tr: break
    n = len(frames)
    stack = lambda t: np.stack([frames[max(t - 3 + c, 0)] for c in range(4)])
    for t in range(4, n - 1):
        window = sum(bright[max(0, t - 8):min(n, t + 3)])
        if bright[t] and (rewards[t - 1] > 0 or rewards[t - 2] > 0) and window <= 2:
            picked["kill"].append(stack(t))
        elif bright[t] and window >= 4:
            picked["death"].append(stack(t))
        elif t % 97 == 0 and not any(bright[max(0, t - 4):t + 1]):
            picked["plain"].append(stack(t))
for k, v in picked.items():
    for i, s in enumerate(v[:6]):
        json.dump((s.astype(np.float32).reshape(-1) / 255.0).round(6).tolist(), open(f"{out}/{k}-{i}.json", "w"))
    print(k, len(v))
