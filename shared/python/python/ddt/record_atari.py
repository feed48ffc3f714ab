"""Record real Atari play (Breakout, BeamRider) with the emulator and write a ddt preference
dataset (trainer/DATASETS.md) of T-REX-style snippet pairs.

    bash scripts/setup-atari.sh        # ale-py 0.12.1 (bundles the ROMs) + gymnasium, once
    $DDT_TOOLS/venv/bin/python -m ddt.record_atari breakout --out data/breakout.safetensors

Demonstrations: 12 per game from a noise-injected controller, epsilon from 1.0 down to 0.05
(with probability epsilon a uniformly random action, else the controller's), sorted by true
return as T-REX's 12 checkpoints were.
- Breakout: the paddle follows the ball using the RAM (paddle x = ram[72], ball x = ram[99],
  ball y = ram[101]); FIRE serves a new ball.
- BeamRider: from the frame, move the ship under the lowest enemy or projectile on screen and
  fire (returns 264-528 at epsilon 1.0, 616-1140 at 0.5, 660-1092 at 0.05 over 3 seeds of 1500
  steps: a ladder, if a noisy one).
Frames: ALE v5 with frame skip 4, sticky actions off, grayscale 210x160 resized to 84x84 (area
average), the score area masked (Breakout: top 10 rows; BeamRider: top 16 and bottom 11), kept as
u8. A state is a stack of the last 4 frames (C, H, W) = (4, 84, 84).
Pairs: 6000 (3000 train, 3000 validation); each compares 50-frame snippets of two demos with
different returns, keeping every 2nd frame (25 stacks); the better demo's snippet starts no
earlier than the worse one's. Label: the better demo is preferred. True demo returns are kept
(`snippet_returns`, metadata) for evaluation only.

Your own frames: write the same tensors with ``ddt.write_dataset``, 4x84x84 u8 observations.
"""
import argparse, json, os, sys, time
import numpy as np

# The preprocessing ddt.gym applies in RL too (one definition), and ddt-learn's dataset writer.
from ddt.atari import GAMES, preprocess_frame, stack_frames
from ddt.dataset import write_dataset


def controller(game, ram, frame, t):
    """The noise-free action: RAM-driven for Breakout, frame-driven for BeamRider."""
    if game == "breakout":
        paddle, ball_x, ball_y = int(ram[72]), int(ram[99]), int(ram[101])
        if ball_y == 0:
            return 1  # FIRE: serve
        target = ball_x - 8  # the paddle's x is its left edge; aim the ball at its middle
        if paddle < target - 2:
            return 2  # RIGHT
        if paddle > target + 2:
            return 3  # LEFT
        return 0
    # BeamRider (210x160 grayscale): the ship is the bright shape in rows 160-181; move under
    # the lowest bright object of the playfield (rows 45-157, the beam lines removed) and fire.
    f = frame.astype(np.int32)
    xs = np.nonzero(f[160:182].max(axis=0) > 100)[0]
    ship = xs.mean() if len(xs) else 80.0
    field = f[45:158].copy()
    field[(field > 60).sum(axis=1) > 60] = 0  # rows lit across the screen are beam lines
    ys, xs = np.nonzero(field > 140)
    if len(xs) == 0:
        return 1 if t % 2 == 0 else 0  # FIRE / NOOP (fire needs a release to repeat)
    target = xs[np.argmax(ys)]
    if target < ship - 6:
        return 8  # LEFTFIRE
    if target > ship + 6:
        return 7  # RIGHTFIRE
    return 1 if t % 2 == 0 else 0


def record(game, epsilon, seed, max_steps):
    import gymnasium as gym
    import ale_py
    gym.register_envs(ale_py)
    env = gym.make(GAMES[game]["id"], obs_type="grayscale", frameskip=4, repeat_action_probability=0.0)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    frames, total = [], 0.0
    for t in range(max_steps):
        frames.append(preprocess_frame(game, obs))
        ram = env.unwrapped.ale.getRAM()
        a = int(rng.integers(env.action_space.n)) if rng.random() < epsilon else controller(game, ram, obs, t)
        obs, r, terminated, truncated, _ = env.step(a)
        total += float(r)
        if terminated or truncated:
            break
    env.close()
    return np.stack(frames), total


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("game", choices=sorted(GAMES))
    p.add_argument("--out", required=True)
    p.add_argument("--demos", type=int, default=12)
    p.add_argument("--pairs", type=int, default=6000)
    p.add_argument("--max-steps", type=int, default=1500, help="agent steps per demonstration (frame skip 4)")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    t0 = time.time()
    eps = np.linspace(1.0, 0.05, a.demos)
    demos = []
    for k, e in enumerate(eps):
        frames, ret = record(a.game, float(e), a.seed * 1000 + k, a.max_steps)
        demos.append((ret, frames, float(e)))
        print(f"demo {k}: epsilon {e:.2f}, {len(frames)} steps, return {ret:.0f}", file=sys.stderr)
    demos.sort(key=lambda d: d[0])
    record_s = time.time() - t0
    # Stacks of the last 4 frames for every step of every demo (the first frame repeated at the start).
    obs, offsets = [], []
    for ret, frames, _ in demos:
        offsets.append(sum(len(f) for _, f, _ in demos[: len(offsets)]))
        obs.append(stack_frames(frames))
    observations = np.concatenate(obs)  # [N, 4, 84, 84] u8
    rng = np.random.default_rng(a.seed)
    L, STRIDE = 50, 2
    steps, snippets, pairs, labels, returns = [], [], [], [], []
    def snippet(d, start):
        snippets.append([len(steps), L // STRIDE])
        steps.extend(offsets[d] + start + np.arange(0, L, STRIDE))
        returns.append(demos[d][0])
        return len(snippets) - 1
    tries = 0
    while len(pairs) < a.pairs:
        tries += 1
        if tries > 100 * a.pairs:
            sys.exit("could not draw enough pairs: are all demos the same return, or shorter than 50 steps?")
        i, j = sorted(rng.choice(len(demos), 2, replace=False))
        if demos[i][0] == demos[j][0]:
            continue
        li, lj = len(demos[i][1]), len(demos[j][1])
        if li < L or lj < L:
            continue
        ti = int(rng.integers(0, li - L + 1))
        if ti > lj - L:
            continue
        tj = int(rng.integers(ti, lj - L + 1))  # the better demo's snippet starts no earlier
        worse, better = snippet(i, ti), snippet(j, tj)
        if rng.random() < 0.5:
            pairs.append([worse, better]); labels.append(1.0)
        else:
            pairs.append([better, worse]); labels.append(0.0)
    split = np.zeros(a.pairs, np.uint8)
    split[rng.permutation(a.pairs)[: a.pairs // 2]] = 1
    meta = {
        "environment": f"atari-{a.game}",
        "source": f"ale-py emulator, {GAMES[a.game]['id']}, frameskip 4, sticky actions off, 84x84, score masked",
        "labeler": "true demo return (T-REX)", "seed": a.seed,
        "extra": {"demo_returns": [d[0] for d in demos], "demo_epsilons": [d[2] for d in demos],
                  "demo_steps": [len(d[1]) for d in demos], "record_seconds": record_s},
    }
    write_dataset(a.out, {
        "observations": observations,
        "steps": np.array(steps, np.int64),
        "snippets": np.array(snippets, np.int64),
        "pairs": np.array(pairs, np.int64),
        "labels": np.array(labels, np.float32),
        "split": split,
        "snippet_returns": np.array(returns, np.float32),
    }, meta)
    print(f"{a.out}: {len(demos)} demos (returns {', '.join(f'{d[0]:.0f}' for d in demos)}), "
          f"{len(observations)} stacks, {a.pairs} pairs; recorded in {record_s:.1f} s, "
          f"{observations.nbytes / 1e6:.0f} MB of frames", file=sys.stderr)


if __name__ == "__main__":
    main()
