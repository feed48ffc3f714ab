"""What do Breakout reward models follow: the bricks already gone, or the moment one is hit?

    $DDT_TOOLS/venv/bin/python shared/python/examples/trex_bricks.py data/atari/breakout.safetensors \
        MODEL [MODEL ...] [--json OUT]

Scores every recorded frame stack of a Breakout dataset (``record_atari.py``) with each reward
model (a tree file or a baseline's model.json, through the ``ddt`` package) and measures two
things on the newest frame of each stack, from the pixels alone:

* missing bricks: the share of the brick band (rows 23-36, columns 5-78 of the 84x84 frame,
  inside the side walls) that is dark;
* a hit: the brick band lost at least ``HIT_PIXELS`` lit pixels from the stack's oldest frame to
  its newest (a brick is about 2 x 4.5 pixels here, 8-10 lit pixels; the ball is 1-4), i.e. a
  brick was broken within the stack's 4 frames.

It prints, per model, the Spearman rank correlation of its reward with the missing bricks, and
the mean reward of hit stacks minus that of non-hit stacks with about as many bricks missing
(the same tenth of the missing-brick range), averaged over the tenths that have both. A reward
of the game's event would be higher at hits at equal damage; a reward of the running count
follows the damage and is indifferent to the hit.
"""
import argparse
import json
import os
import struct
import sys

import numpy as np

import ddt

BAND_ROWS = slice(23, 37)
BAND_COLS = slice(5, 79)
DARK = 20
HIT_PIXELS = 6
TENTHS = 10


def read_observations(path):
    """The ``observations`` tensor of a safetensors file, memory-mapped (U8 [N, 4, 84, 84])."""
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
    spec = header.get("observations")
    if spec is None or spec["dtype"] != "U8" or len(spec["shape"]) != 4:
        sys.exit(f"{path}: expected U8 observations [N, C, H, W], found {spec}")
    start, _ = spec["data_offsets"]
    return np.memmap(path, np.uint8, "r", offset=8 + n + start, shape=tuple(spec["shape"]))


def ranks(x):
    """Ranks 0..n-1 with ties given their mean rank."""
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    _, inverse = np.unique(x, return_inverse=True)
    sums = np.bincount(inverse, r)
    counts = np.bincount(inverse)
    return (sums / counts)[inverse]


def spearman(a, b):
    return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def brick_measures(obs):
    band = obs[:, :, BAND_ROWS, BAND_COLS]
    lit = (band >= DARK).reshape(len(obs), obs.shape[1], -1).sum(axis=2)
    missing = 1.0 - lit[:, -1] / band[0, 0].size
    hit = (lit[:, 0] - lit[:, -1]) >= HIT_PIXELS
    return missing, hit


def hit_effect(reward, missing, hit):
    """Mean reward of hit minus non-hit stacks within each tenth of the damage range."""
    edges = np.linspace(missing.min(), missing.max() + 1e-9, TENTHS + 1)
    tenth = np.digitize(missing, edges) - 1
    diffs = [
        reward[(tenth == k) & hit].mean() - reward[(tenth == k) & ~hit].mean()
        for k in range(TENTHS)
        if ((tenth == k) & hit).any() and ((tenth == k) & ~hit).any()
    ]
    return float(np.mean(diffs)) if diffs else float("nan"), len(diffs)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("data")
    p.add_argument("models", nargs="+")
    p.add_argument("--json", help="also write the numbers here")
    a = p.parse_args()
    obs = read_observations(a.data)
    missing, hit = brick_measures(obs)
    print(f"{a.data}: {len(obs)} stacks, missing bricks {missing.min():.3f}-{missing.max():.3f}, "
          f"{int(hit.sum())} hits")
    out = {"stacks": len(obs), "hits": int(hit.sum()), "models": {}}
    for path in a.models:
        model = ddt.load(path)
        reward = np.concatenate([model.reward(np.ascontiguousarray(obs[i:i + 256]))
                                 for i in range(0, len(obs), 256)]).astype(np.float64)
        spread = float(reward.std())
        if not np.isfinite(spread) or spread == 0.0:
            sys.exit(f"{path}: its reward is the same ({reward[0]}) for every stack, or not finite: "
                     "nothing to correlate")
        rho = spearman(reward, missing)
        effect, tenths = hit_effect(reward, missing, hit)
        print(f"{path}: Spearman with missing bricks {rho:+.3f}; hit minus no hit at equal damage "
              f"{effect:+.4f} ({effect / spread:+.2f} reward std, over {tenths} tenths)")
        out["models"][path] = {"spearman_missing_bricks": rho, "hit_effect": effect,
                               "hit_effect_in_std": effect / spread, "tenths": tenths}
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump(out, f, indent=1)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
