#!/usr/bin/env python3
"""A2C on Atari with a ddt reward model (a tree's soft or argmax reward, the T-REX CNN's) or the
game's own reward, at rl-baselines3-zoo's Atari settings; policies evaluated on the true score.

    bash scripts/setup-atari.sh && bash scripts/setup-sb3.sh     # ale-py, SB3 + torch, once
    PY=$DDT_TOOLS/venv/bin/python
    $PY -m ddt.atari_rl run --reward true --seed 0 --steps 1000000 --out docs/reproduction/atari-rl
    $PY -m ddt.atari_rl run --reward soft --model www/trees/atari-breakout.json --seed 0 ...
    $PY -m ddt.atari_rl run --reward argmax --model www/trees/atari-breakout.json ...
    $PY -m ddt.atari_rl run --reward soft --model docs/reproduction/atari-trex/trex-cnn.json ...
    $PY -m ddt.atari_rl report --out docs/reproduction/atari-rl   # report.md + curves

Training (the zoo's A2C for Atari): SB3's AtariWrapper (no-op starts, frame skip 4 with max
pooling, a lost life ends the agent's episode, FIRE on reset, 84x84 grayscale), 4 stacked
frames, CnnPolicy, 16 environments, n_steps 5, lr 7e-4, ent_coef 0.01, vf_coef 0.25, RMSprop
(TF-like) eps 1e-5; ALE v5 with sticky actions off, as the recorder played. With ``--reward
true`` the agent learns the game's reward clipped to its sign (the zoo's setting); otherwise
the learned reward, not clipped, of the state each action reached, computed on the recorder's
preprocessing (``ddt.atari``: ALE's grayscale screen after the 4 skipped frames, area-averaged
to 84x84, score area masked, the last 4 such frames), all environments in one batched call.

Evaluation: ``--eval-episodes`` full games (all lives) with the final policy, actions sampled
from it, on the game's true score. Every run is a cell, ``OUT/cells/<game>__<reward>__seed<N>.json``:
the evaluation returns (mean, std, IQM), the training curve (true score of each finished game
against steps), steps per second and the reward model's share of the wall time. Training
checkpoints every ``--checkpoint-every`` steps to ``OUT/checkpoints/``; a run started again
continues from its checkpoint (new episodes from there), and a finished cell asked for more steps
goes on from its checkpoint the same way. Progress: one JSON line per checkpoint
on stderr.
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

try:
    import ddt
    from ddt import atari
except ImportError as e:
    sys.exit(f"atari_rl: the ddt Python package is missing ({e}); run scripts/setup.sh and use "
             "$DDT_TOOLS/venv/bin/python")
try:
    import gymnasium
    import torch
    from stable_baselines3 import A2C
    from stable_baselines3.common.atari_wrappers import AtariWrapper
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper, VecFrameStack
    from threadpoolctl import threadpool_limits
except ImportError as e:
    sys.exit(f"atari_rl: {e}; install the optional parts with bash scripts/setup-atari.sh and "
             "bash scripts/setup-sb3.sh")

N_ENVS = 16
REPO = Path(__file__).resolve().parents[2]


class RecorderStack(gymnasium.Wrapper):
    """Puts the recorder's (4, 84, 84) uint8 stack of the state each step reached into
    ``info["ddt_stack"]``: ALE's grayscale screen after the step (the last of the skipped frames,
    the frame ALE v5 with frame skip 4 returns), preprocessed as ``ddt.atari`` does. A lost life
    continues the stack (the recorder's episodes are whole games); a new game restarts it."""

    def __init__(self, env, game):
        super().__init__(env)
        self.game, self.stack = game, atari.FrameStack()
        self.ale = env.unwrapped.ale

    def _frame(self):
        return atari.preprocess_frame(self.game, self.ale.getScreenGrayscale())

    def reset(self, **kwargs):
        # AtariWrapper's EpisodicLifeEnv: was_real_done is False after a lost life (its reset
        # then only steps a no-op), True at the start and after a game's end or time limit.
        new_game = self.env.get_wrapper_attr("was_real_done")
        obs, info = self.env.reset(**kwargs)
        stack = self.stack.reset(self._frame()) if new_game else self.stack.push(self._frame())
        return obs, dict(info, ddt_stack=stack)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, dict(info, ddt_stack=self.stack.push(self._frame()))


class LearnedAtariReward(VecEnvWrapper):
    """Replaces every environment's reward by ``model``'s reward of ``info["ddt_stack"]`` (one
    batched call per step); the environment's reward stays in ``info["true_reward"]``. Times
    the model's calls (``seconds``)."""

    def __init__(self, venv, model, mode):
        super().__init__(venv)
        self.model, self.mode, self.seconds = model, mode, 0.0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        stacks = np.stack([info["ddt_stack"] for info in infos])
        t0 = time.perf_counter()
        learned = np.asarray(self.model.reward(stacks, mode=self.mode), dtype=np.float32)
        self.seconds += time.perf_counter() - t0
        for info, r in zip(infos, rewards):
            info["true_reward"] = float(r)
        return obs, learned, dones, infos


def make_env(game, seed, rank, clip_reward):
    def thunk():
        import ale_py
        gymnasium.register_envs(ale_py)
        env = gymnasium.make(atari.GAMES[game]["id"], frameskip=1, repeat_action_probability=0.0)
        env = Monitor(env)  # whole games, the true score
        env = AtariWrapper(env, clip_reward=clip_reward)
        env = RecorderStack(env, game)
        env.reset(seed=seed * 1000 + rank)
        env.action_space.seed(seed * 1000 + rank)
        return env
    return thunk


def make_venv(args, n_envs, seed):
    venv = DummyVecEnv([make_env(args.game, seed, r, args.reward == "true") for r in range(n_envs)])
    learned = None
    if args.reward != "true":
        learned = LearnedAtariReward(venv, ddt.load(args.model), args.reward)
        venv = learned
    return VecFrameStack(venv, 4), learned


class Progress(BaseCallback):
    """Records finished games (true score) and checkpoints every ``every`` steps."""

    def __init__(self, every, save, state):
        super().__init__()
        self.every, self.save, self.state = every, save, state
        self.next = (state["steps"] // every + 1) * every

    def _on_step(self):
        for info in self.locals["infos"]:
            if "episode" in info:
                self.state["curve"].append([int(self.num_timesteps), float(info["episode"]["r"])])
        if self.num_timesteps >= self.next:
            self.next += self.every
            self.save(self.model, int(self.num_timesteps))
        return True


def iqm(x):
    x = np.sort(np.asarray(x, float))
    q = len(x) // 4
    return float(x[q:len(x) - q].mean()) if len(x) else float("nan")


def evaluate(model, args):
    venv, _ = make_venv(args, 1, 10_000 + args.seed)
    returns, obs = [], venv.reset()
    while len(returns) < args.eval_episodes:
        action, _ = model.predict(obs, deterministic=False)
        obs, _, _, infos = venv.step(action)
        returns += [float(i["episode"]["r"]) for i in infos if "episode" in i]
    venv.close()
    return returns


def limit_threads(n):
    """At most ``n`` threads for torch, OpenCV and every BLAS / OpenMP pool loaded (numpy's OpenBLAS
    resizes the frames): a pool of more threads than its share of the cores spins against the jobs
    beside it (a T-REX CNN cell beside a 1-thread training run: under 57 steps/s uncapped, 303
    capped)."""
    import cv2
    torch.set_num_threads(n)
    cv2.setNumThreads(n)
    threadpool_limits(n)


def cell_name(args):
    if args.reward == "true":
        return f"{args.game}__true__seed{args.seed}"
    model = Path(args.model)
    label = model.parent.name if model.name == "model.json" else model.stem
    return f"{args.game}__{label}__{args.reward}__seed{args.seed}"


def atomic_json(path, value):
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=1))
    tmp.replace(path)  # a finished file or the one before: never half a file


def run(args):
    if args.reward != "true" and not args.model:
        sys.exit("atari_rl: --reward soft/argmax needs --model (a tree or a model.json)")
    limit_threads(args.threads)
    label = reward_label(args.reward, args.model)  # read now: the file may be gone hours later
    out = Path(args.out)
    name = cell_name(args)
    cell_path = out / "cells" / f"{name}.json"
    if cell_path.exists():
        done = json.loads(cell_path.read_text()).get("steps", 0)
        if done >= args.steps:
            print(f"{cell_path}: done ({done} steps), skipped", file=sys.stderr)
            return
        # A longer run of a finished cell goes on from its checkpoint; the shorter cell stays
        # until the longer one replaces it.
        if not (out / "checkpoints" / f"{name}.zip").exists():
            sys.exit(f"atari_rl: {cell_path} has {done} steps, --steps asks {args.steps}, and its "
                     f"checkpoint {out / 'checkpoints' / (name + '.zip')} is gone: delete the cell "
                     "to start again")
    (out / "cells").mkdir(parents=True, exist_ok=True)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    ckpt, state_path = out / "checkpoints" / f"{name}.zip", out / "checkpoints" / f"{name}.json"
    state = {"steps": 0, "curve": [], "seconds": 0.0, "reward_seconds": 0.0}
    venv, learned = make_venv(args, N_ENVS, args.seed)
    if ckpt.exists() and state_path.exists():
        state = json.loads(state_path.read_text())
        model = A2C.load(ckpt, env=venv, device="cpu")
        print(f"{name}: continuing from step {state['steps']}", file=sys.stderr)
    else:
        model = A2C("CnnPolicy", venv, n_steps=5, learning_rate=7e-4, ent_coef=0.01, vf_coef=0.25,
                    policy_kwargs=dict(optimizer_class=RMSpropTFLike, optimizer_kwargs=dict(eps=1e-5)),
                    seed=args.seed, device="cpu", verbose=0)
    t0, reward0, steps0 = time.time(), state["reward_seconds"], state["steps"]

    def save(m, steps):
        m.save(str(ckpt) + ".tmp.zip")
        os.replace(str(ckpt) + ".tmp.zip", ckpt)
        state.update(steps=steps, seconds=state["seconds"] + time.time() - t_last[0],
                     reward_seconds=reward0 + (learned.seconds if learned else 0.0))
        t_last[0] = time.time()
        atomic_json(state_path, state)
        recent = [r for _, r in state["curve"][-50:]]
        print(json.dumps({"cell": name, "steps": steps, "seconds": round(state["seconds"], 1),
                          "steps_per_second": round((steps - steps0) / (time.time() - t0), 1),
                          "recent_true_score": round(float(np.mean(recent)), 2) if recent else None}),
              file=sys.stderr, flush=True)

    t_last = [time.time()]
    remaining = args.steps - state["steps"]
    if remaining > 0:
        model.learn(remaining, callback=Progress(args.checkpoint_every, save, state),
                    reset_num_timesteps=state["steps"] == 0)
        save(model, int(model.num_timesteps))
    venv.close()
    returns = evaluate(model, args)
    cell = {"game": args.game, "reward": args.reward, "model": args.model,
            "reward_label": label, "seed": args.seed,
            "steps": state["steps"], "n_envs": N_ENVS, "threads": args.threads,
            "eval": {"returns": returns, "mean": float(np.mean(returns)), "std": float(np.std(returns)),
                     "iqm": iqm(returns), "episodes": len(returns), "actions": "sampled from the policy"},
            "curve": state["curve"], "seconds": state["seconds"], "reward_seconds": state["reward_seconds"],
            "reward_share": state["reward_seconds"] / state["seconds"] if state["seconds"] else 0.0,
            "steps_per_second": state["steps"] / state["seconds"] if state["seconds"] else 0.0,
            "versions": versions()}
    atomic_json(cell_path, cell)
    print(f"{cell_path}: written; true score {cell['eval']['mean']:.1f} (std {cell['eval']['std']:.1f}, "
          f"IQM {cell['eval']['iqm']:.1f}) over {len(returns)} games", file=sys.stderr)


# The paper's Breakout row (Kalra & Brown, Table: A2C for 10M steps; mean (IQM) of the true score).
PAPER_BREAKOUT = {
    "tree soft": (20.2, 12.8), "tree argmax": (50.0, 16.6),
    "penalised tree soft": (83.5, 29.3), "penalised tree argmax": (51.5, 15.0),
    "T-REX CNN": (58.3, 48.9),
}


def reward_label(reward, model):
    """The paper's name for a reward: the ground truth, a (penalised) tree's soft or argmax output,
    or the T-REX CNN; read from the model file (a tree's ``metadata.training.penalty_lambda``, a
    baseline's ``model.config.model``), so any file name gets its row."""
    if reward == "true":
        return "ground truth (clipped)"
    path = Path(model)
    if not path.is_absolute() and not path.exists():
        path = REPO / path  # cells name their models relative to the repository
    try:
        head = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        sys.exit(f"atari_rl: cannot read the reward model {model} to name its row: {e}")
    if head.get("format") == "ddt-train-model":
        kind = head.get("model", {}).get("config", {}).get("model")
        return "T-REX CNN" if kind == "cnn" else f"{kind} baseline"
    training = (head.get("metadata") or {}).get("training") or {}
    penalty = training.get("penalty_lambda") or 0.0
    return f"{'penalised tree' if float(penalty) > 0 else 'tree'} {reward}"


def cell_label(cell):
    """A cell's row name: written by ``run`` (``reward_label``), else read from its model file."""
    return cell.get("reward_label") or reward_label(cell["reward"], cell["model"])


def row_order(cell):
    """The paper's order of its row (the ground truth first), then the seed."""
    order = ["ground truth (clipped)", *PAPER_BREAKOUT]
    label = cell_label(cell)
    return (order.index(label) if label in order else len(order), label, cell["seed"])


def scores_per_interval(cell, every=100_000):
    """The mean true score of the training games that ended in each ``every`` steps."""
    pts = np.asarray(cell["curve"], float).reshape(-1, 2)
    bins = (np.maximum(pts[:, 0] - 1, 0) // every).astype(int)
    return [float(pts[bins == b, 1].mean()) if (bins == b).any() else float("nan")
            for b in range(int(np.ceil(cell["steps"] / every)))]


def pooled_rows(cells):
    """One row per reward run with two or more seeds at the same steps, in the order of
    ``cells``: the true score over every evaluation game of those seeds (the paper's statistic
    pools seeds and episodes)."""
    groups = {}
    for c in cells:
        groups.setdefault((cell_label(c), c["steps"]), []).append(c)
    rows = []
    for (label, steps), group in groups.items():
        if len(group) < 2:
            continue
        games = np.concatenate([np.asarray(c["eval"]["returns"], float) for c in group])
        seeds = ", ".join(f"{c['eval']['mean']:.1f} (seed {c['seed']})" for c in group)
        rows.append(f"| {label} | {steps:,} | {len(group)} | {games.mean():.1f} ({games.std():.1f}), "
                    f"{iqm(games):.1f} over {len(games)} | {seeds} |")
    if not rows:
        return []
    return ["Over seeds (every evaluation game of a reward's seeds pooled):", "",
            "| reward | steps | seeds | mean (std), IQM over games | each seed's mean |",
            "|---|---|---|---|---|", *rows, ""]


def mean_curves(cells, window=100):
    """Per reward, in the order of ``cells``: (label, seeds, steps, score), the running mean
    over ``window`` finished training games of each seed, averaged over the reward's seeds on
    the steps all of them cover (500 points)."""
    groups = {}
    for c in cells:
        pts = np.asarray(c["curve"], float).reshape(-1, 2)
        if len(pts):
            k = min(window, len(pts))
            groups.setdefault(cell_label(c), []).append((pts[k - 1:, 0], np.convolve(pts[:, 1], np.ones(k) / k, "valid")))
    curves = []
    for label, runs in groups.items():
        lo, hi = max(x[0] for x, _ in runs), min(x[-1] for x, _ in runs)
        steps = np.linspace(lo, hi, 500) if hi > lo else np.array([lo])
        score = np.mean([np.interp(steps, x, y) for x, y in runs], axis=0)
        curves.append((label, len(runs), steps, score))
    return curves


def curve_png(cells, path, width=1140, height=420, window=100, legend=290):
    """Each reward's training curve (the true score of finished games, a running mean over
    ``window`` games, against environment steps, averaged over its seeds) as a PNG drawn with
    OpenCV; the legend in a column ``legend`` pixels wide right of the plot, off the curves."""
    import cv2
    img = np.full((height, width, 3), 255, np.uint8)
    left, right, top, bottom = 60, width - 20 - legend, 20, height - 50
    curves = mean_curves(cells, window)
    x_max = max([x.max() for _, _, x, _ in curves] + [1.0])
    y_max = max([y.max() for _, _, _, y in curves] + [1.0]) * 1.1
    to_px = lambda x, y: (int(left + (right - left) * x / x_max), int(bottom - (bottom - top) * y / y_max))
    cv2.rectangle(img, (left, top), (right, bottom), (180, 180, 180), 1)
    for i in range(6):
        y = y_max * i / 5
        cv2.putText(img, f"{y:.1f}", (5, to_px(0, y)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (90, 90, 90), 1)
        x = x_max * i / 5
        cv2.putText(img, f"{x / 1e6:.1f}M", (to_px(x, 0)[0] - 12, bottom + 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (90, 90, 90), 1)
    # BGR (OpenCV), matplotlib's tab10: one colour per reward, never repeated below 10 rewards.
    colours = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148),
               (75, 86, 140), (194, 119, 227), (127, 127, 127), (34, 189, 188), (207, 190, 23)]
    for i, (label, seeds, x, y) in enumerate(curves):
        colour = colours[i % len(colours)]
        pts = np.array([to_px(a, b) for a, b in zip(x, y)], np.int32)
        cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
        name = f"{label}, {seeds} seeds" if seeds > 1 else f"{label}, 1 seed"
        cv2.putText(img, name, (right + 15, top + 12 + 20 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
    cv2.putText(img, f"true score per training game (running mean of {window}, mean over seeds) against environment steps",
                (left, height - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (60, 60, 60), 1, cv2.LINE_AA)
    tmp = path.with_suffix(".tmp.png")
    cv2.imwrite(str(tmp), img)
    tmp.replace(path)


def report(args):
    """OUT/report.md (the paper's Breakout table beside the finished cells) and
    OUT/learning-curves.png, from OUT/cells/*.json."""
    out = Path(args.out)
    cells = [json.loads(p.read_text()) for p in sorted((out / "cells").glob("*.json"))]
    cells = [c for c in cells if c.get("game") == "breakout"]
    if not cells:
        sys.exit(f"atari_rl report: no Breakout cells in {out / 'cells'}")
    for c in cells:  # an older cell's name is read from its model file once, here
        c["reward_label"] = cell_label(c)
    cells.sort(key=row_order)
    rows = ["| reward | paper (10M steps): mean (IQM) | ours: steps | mean (std), IQM over games | steps/s | reward's share of wall time |",
            "|---|---|---|---|---|---|"]
    for c in cells:
        paper = PAPER_BREAKOUT.get(cell_label(c))
        e = c["eval"]
        rows.append(f"| {cell_label(c)}, seed {c['seed']} | {f'{paper[0]} ({paper[1]})' if paper else '-'} | "
                    f"{c['steps']:,} | {e['mean']:.1f} ({e['std']:.1f}), {e['iqm']:.1f} over {e['episodes']} | "
                    f"{c['steps_per_second']:.0f} | {100 * c['reward_share']:.0f}% |")
    missing = [k for k in PAPER_BREAKOUT if k not in {cell_label(c) for c in cells}]
    intervals = max(len(scores_per_interval(c)) for c in cells)
    per_interval = [f"| cell | {' | '.join(f'{k + 1}00k' for k in range(intervals))} |",
                    f"|---|{'---|' * intervals}"]
    for c in cells:
        scores = [f"{x:.2f}" if x == x else "-" for x in scores_per_interval(c)]
        per_interval.append(f"| {cell_label(c)}, seed {c['seed']} | {' | '.join(scores + ['-'] * (intervals - len(scores)))} |")
    curve_png(cells, out / "learning-curves.png")
    text = "\n".join([
        "# Atari RL at CPU scale: A2C on Breakout (`python -m ddt.atari_rl report`)", "",
        "The paper ran A2C for 10M steps and evaluated 10 seeds x 100 episodes; these cells ran the",
        "steps shown on 2 CPU cores and evaluated 30 full games of the final policy (actions sampled).", "",
        *rows, "", *pooled_rows(cells),
        f"Not run yet: {', '.join(missing)}." if missing else "Every reward of the paper's row has a cell.", "",
        "The training games' mean true score in each 100k steps (games that ended in them):", "",
        *per_interval, "",
        "![training curves](learning-curves.png)", ""])
    tmp = out / "report.md.tmp"
    tmp.write_text(text)
    tmp.replace(out / "report.md")
    print(f"{out / 'report.md'}: {len(cells)} cells; {out / 'learning-curves.png'}", file=sys.stderr)


def versions():
    from importlib.metadata import version
    return {p: version(p) for p in ("stable-baselines3", "torch", "gymnasium", "ale-py")}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="train and evaluate one cell (resumes from its checkpoint)")
    r.add_argument("--game", choices=sorted(atari.GAMES), default="breakout")
    r.add_argument("--reward", choices=["true", "soft", "argmax"], required=True,
                   help="the game's reward, or the model's soft / argmax (trees only) reward")
    r.add_argument("--model", help="a tree (.json) or a baseline's model.json (the T-REX CNN)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--steps", type=int, default=1_000_000, help="environment steps (agent steps x 16 envs)")
    r.add_argument("--eval-episodes", type=int, default=30)
    r.add_argument("--checkpoint-every", type=int, default=100_000)
    r.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                   help="threads for torch, OpenCV and numpy's BLAS")
    r.add_argument("--out", required=True)
    rep = sub.add_parser("report", help="OUT/report.md and OUT/learning-curves.png from the finished cells")
    rep.add_argument("--out", required=True)
    args = p.parse_args()
    (run if args.command == "run" else report)(args)


if __name__ == "__main__":
    main()
