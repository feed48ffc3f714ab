"""The RLHF loop in Python, for any gymnasium environment and any Stable-Baselines3 algorithm:
the agent acts on the current reward tree, clips of its own episodes are judged by a teacher,
the tree retrains from its previous weights, the agent goes on. The round logic is ddt-learn's
(``ddt.RewardLoop``), the same as ``ddt-train loop cartpole``'s::

    import ddt.gym, ddt.rlhf
    rounds = ddt.rlhf.run(lambda: ddt.gym.FixedHorizonCartPole(start="out"), out="runs/py-loop",
                          budgets=(50, 100), per_round=10, steps_per_round=10_000)
    rounds[-1]["true_return"]           # the agent's mean true return, deterministic actions

Each round writes ``out/rounds/NNN/`` (``tree.json``, loadable by the explorer, and
``round.json``), and ``out/state/`` (the loop, its labels and the agent) after every round; a run
whose ``out`` holds a state continues from it (``resume=True``). SB3's own random streams are
not part of the state, so a resumed run goes on from the same tree and agent but not along the
same draws as one never stopped (``ddt-train loop cartpole``'s resume is exact).

The reward the agent sees is the tree's soft reward of ``features(observation)`` after each step
(default: the observation vector); the teacher's true reward per step is the environment's own.
Needs stable-baselines3 (``bash scripts/setup-sb3.sh``).
"""
import json
import os
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnvWrapper

from ._ddt import RewardLoop

TEACHERS = ("oracle", "stochastic", "mistake", "myopic", "skip", "equal")


class LoopVecEnv(VecEnvWrapper):
    """``venv`` rewarded by ``tree`` (replaceable: ``.tree = ...``) on ``features`` of the state
    each action reached, recording every finished episode's features and true rewards.

    An episode that terminated (not one cut by a time limit) is padded to a whole number of
    ``clip_len`` states with its last state at true reward 0, the absorbing state after the
    end: a fallen Hopper gets nothing more, and its fall stays in a clip the teacher sees
    instead of in a tail too short to cut."""

    def __init__(self, venv, tree, features, clip_len=1):
        super().__init__(venv)
        self.clip_len = clip_len
        # tree None: the environment's own reward (the ground-truth run beside a loop).
        self.tree, self.features = tree, features
        self.running = [([], []) for _ in range(venv.num_envs)]
        self.finished = []

    def reset(self):
        self.running = [([], []) for _ in range(self.num_envs)]
        return self.venv.reset()

    def take_episodes(self):
        """The episodes finished since the last call: a list of (features (T, F), rewards (T,))."""
        done, self.finished = self.finished, []
        return done

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        reached = np.array(obs, copy=True)
        for i in np.flatnonzero(dones):
            reached[i] = infos[i]["terminal_observation"]
        feats = np.ascontiguousarray(self.features(reached), dtype=np.float32)
        learned = (np.asarray(rewards, np.float32) if self.tree is None
                   else np.asarray(self.tree.reward(feats), dtype=np.float32))
        for i, (f, r) in enumerate(zip(feats, rewards)):
            self.running[i][0].append(f)
            self.running[i][1].append(float(r))
            infos[i]["true_reward"] = float(r)
            if dones[i]:
                fs, rs = self.running[i]
                if not infos[i].get("TimeLimit.truncated", False):
                    pad = -len(rs) % self.clip_len
                    fs, rs = fs + [fs[-1]] * pad, rs + [0.0] * pad
                self.finished.append((np.asarray(fs, np.float32), np.asarray(rs, np.float32)))
                self.running[i] = ([], [])
        return obs, learned, dones, infos


def evaluate(agent, make_env, episodes, seed):
    """Mean true return of ``episodes`` deterministic episodes of ``make_env()``."""
    env = make_env()
    total = 0.0
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done = False
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
    return total / episodes


def _write_json(path, value):
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(value, indent=2))
    os.replace(tmp, path)


def _answers(loop, teacher, answers_dir, round_dir, timeout):
    """The teacher's answers to the loop's proposal: simulated, or a person's answers file."""
    if teacher in TEACHERS:
        return loop.simulate(teacher), f"the {teacher} teacher"
    if teacher != "file":
        raise ValueError(f"teacher: expected one of {TEACHERS + ('file',)}, found {teacher!r}")
    from .dataset import read_dataset
    queries = round_dir / "queries.safetensors"
    fingerprint = loop.write_queries(str(queries))
    started = time.monotonic()
    while True:
        for f in sorted(Path(answers_dir).glob("*.safetensors")):
            d = read_dataset(f)
            lab = d.meta.get("extra", {}).get("labelling", {})
            if lab.get("source_fingerprint") == fingerprint:
                # A person's file, or a merge of several (then the majority is the `train
                # --labels majority` choice of ddt-train, not made here: one answer per query).
                return [(int(p), float(l)) for p, l in zip(lab["source_pairs"], d.tensors["labels"])], str(f)
        if timeout is not None and time.monotonic() - started > timeout:
            raise TimeoutError(f"no answers to {queries} (fingerprint {fingerprint}) in {answers_dir} within {timeout} s")
        time.sleep(0.5)


def run(make_env, *, out, features=None, feature_names=None, environment="gym", pool=None,
        teacher="oracle", query="disagreement", budgets=(100,), per_round=10, steps_per_round=10_000,
        clip_len=50, ensemble=3, n_envs=4, algo=None, algo_kwargs=None, seed=0, eval_episodes=5,
        episode_len=None, answers=None, answers_timeout=None, resume=True, progress=print,
        rounds=None):
    """Runs the loop until the largest of ``budgets`` labels, then one more round of the agent
    on the last tree; returns every round's record (also in ``out/rounds.json``).

    ``make_env``: a function returning a gymnasium environment. ``features``: observations (N,
    ...) -> features (N, F) the tree reads (default: the flattened observation);
    ``feature_names``: their names. ``algo``: an SB3 algorithm class (default PPO) with
    ``algo_kwargs``. ``teacher``: one of B-Pref's six or ``"file"`` (queries written to each
    round's ``queries.safetensors``, answers awaited in ``answers``). ``episode_len``: the
    environment's episode length for the teachers' return scale (default: its time limit).
    ``teacher="none"`` asks nothing and trains the agent on the environment's own reward for
    ``rounds`` rounds (the ground-truth run a loop is normalised by, evaluated at the same
    steps)."""
    from stable_baselines3 import PPO
    algo = PPO if algo is None else algo
    out = Path(out)
    features = (lambda o: np.asarray(o, np.float32).reshape(len(o), -1)) if features is None else features
    probe = make_env()
    obs0, _ = probe.reset(seed=seed)
    width = np.asarray(features(np.asarray(obs0)[None]), np.float32).shape[1]
    names = list(feature_names) if feature_names is not None else [f"obs_{j}" for j in range(width)]
    if episode_len is None:
        spec = getattr(probe, "spec", None)
        episode_len = getattr(spec, "max_episode_steps", None) or getattr(probe, "horizon", None) or 1000
    if not budgets or min(budgets) < 1 or per_round < 1:
        raise ValueError(f"budgets and per_round: expected label counts >= 1, found {budgets} and {per_round}")
    state = out / "state"
    venv = make_vec_env(make_env, n_envs=n_envs, seed=seed)
    if resume and (state / "loop.json").exists():
        loop = RewardLoop.restore(str(state))
        records = json.loads((out / "rounds.json").read_text())
        env = LoopVecEnv(venv, loop.tree(), features, clip_len)
        agent = algo.load(state / "agent.zip", env=env)
    else:
        loop = RewardLoop(names, environment=environment, pool=None if pool is None else str(pool),
                          clip_len=clip_len, per_round=per_round, query=query, ensemble=ensemble, seed=seed)
        loop.retrain()  # the pool's tree (an untrained one without a pool)
        records = []
        env = LoopVecEnv(venv, loop.tree(), features, clip_len)
        agent = algo("MlpPolicy", env, seed=seed, verbose=0, **(algo_kwargs or {}))
    last = max(budgets)
    ground_truth = teacher == "none"
    if ground_truth:
        env.tree = None
        rounds = rounds if rounds is not None else -(-last // per_round) + 2
    while not records or records[-1]["asked"] > 0 or records[-1]["round"] == 0 or (ground_truth and len(records) < rounds):
        r = len(records)
        t0 = time.monotonic()
        if r > 0:
            agent.learn(steps_per_round, reset_num_timesteps=False)
        t_agent = time.monotonic() - t0
        episodes = env.take_episodes()
        before = loop.answered
        count = min(per_round, min([b for b in budgets if b > before], default=last) - before) if before < last and not ground_truth else 0
        round_dir = out / "rounds" / f"{r:03d}"
        round_dir.mkdir(parents=True, exist_ok=True)
        t1 = time.monotonic()
        asked, retrained, source = 0, None, None
        if r > 0 and count > 0:
            asked = loop.propose(episodes, episode_len, count)
            given, source = _answers(loop, teacher, answers, round_dir, answers_timeout)
            loop.add(given, source)
            retrained = loop.retrain()
            env.tree = loop.tree()
        t_loop = time.monotonic() - t1
        record = {"round": r, "agent_steps": int(agent.num_timesteps), "labels_before": before,
                  "labels_after": loop.answered, "asked": asked, "episodes": len(episodes),
                  "true_return": evaluate(agent, make_env, eval_episodes, 10_000 + seed),
                  "retrained": retrained, "teacher": source,
                  "seconds": {"agent": t_agent, "loop": t_loop}}
        if env.tree is not None:
            (round_dir / "tree.json").write_text(env.tree.to_json())
        _write_json(round_dir / "round.json", record)
        records.append(record)
        _write_json(out / "rounds.json", records)
        loop.save(str(state))
        agent.save(state / "agent.zip")
        if progress:
            progress(f"round {r}: {record['labels_after']} labels, {record['agent_steps']} agent steps, "
                     f"true return {record['true_return']:.1f}; agent {t_agent:.1f} s, loop {t_loop:.2f} s")
        if r > 0 and asked == 0 and not ground_truth:
            break
    return records


#: Hopper-v5's observation (positions without x, then velocities), gymnasium's documentation.
HOPPER_NAMES = ("torso_z", "torso_angle", "thigh_angle", "leg_angle", "foot_angle",
                "torso_x_velocity", "torso_z_velocity", "torso_angular_velocity",
                "thigh_angular_velocity", "leg_angular_velocity", "foot_angular_velocity")


def _run_command(a):
    import gymnasium
    import torch
    torch.set_num_threads(a.threads)
    per_round = -(-a.budget // a.asking_rounds)
    rollout = 2048  # SB3 PPO's n_steps with one environment: learn() runs whole rollouts
    steps_per_round = -(-a.steps // (a.asking_rounds + 1) // rollout) * rollout
    names = HOPPER_NAMES if a.env.startswith("Hopper") else None
    started = time.monotonic()
    records = run(lambda: gymnasium.make(a.env), out=a.out, feature_names=names, environment=f"gym-{a.env}",
                  teacher=a.teacher, query=a.query, budgets=(a.budget,), per_round=per_round,
                  steps_per_round=steps_per_round, clip_len=a.clip_len, n_envs=1, seed=a.seed,
                  eval_episodes=a.eval_episodes, rounds=a.asking_rounds + 2)
    print(f"{len(records)} rounds, {records[-1]['agent_steps']} agent steps, true return "
          f"{records[-1]['true_return']:.1f}, {time.monotonic() - started:.0f} s")


def node_weights(tree_json, top=3):
    """Per node of a tree file's JSON text: its ``top`` features by |weight|, as (name, weight)."""
    spec = json.loads(tree_json)
    names = spec["input"]["names"]
    out = []
    for node in spec["nodes"]:
        w = node["weights"]
        order = sorted(range(len(w)), key=lambda j: -abs(w[j]))[:top]
        out.append([(names[j], w[j]) for j in order])
    return out


def report(runs, ground_truth):
    """Markdown: per loop run directory (``run`` outputs, one per seed under each), the true
    return of the last three rounds normalised by the ground-truth run of the same seed at the
    same rounds (B-Pref's measure: the same agent steps), the wall time per 100k agent steps,
    and the last tree's nodes."""
    def records(d):
        return json.loads((Path(d) / "rounds.json").read_text())
    lines = ["| run | seed | labels | agent steps | true return (last 3 rounds) | ground truth (same rounds) | normalised | agent s / 100k steps |",
             "|---|---|---|---|---|---|---|---|"]
    trees = []
    for d in runs:
        for seed_dir in sorted(p for p in Path(d).glob("seed-*") if p.is_dir()):
            rec = records(seed_dir)
            gt_dir = Path(ground_truth) / seed_dir.name
            gt = records(gt_dir) if (gt_dir / "rounds.json").exists() else []
            last = rec[-1]
            # The mean of the last three rounds' evaluations, on both sides (one round's few
            # episodes are noisy), at the same rounds, so the same agent steps.
            tail = [r for r in rec if r["round"] > last["round"] - 3]
            same = [g for g in gt if g["round"] in {r["round"] for r in tail}]
            mine = sum(r["true_return"] for r in tail) / len(tail)
            theirs = sum(g["true_return"] for g in same) / len(same) if len(same) == len(tail) else float("nan")
            agent = sum(r["seconds"]["agent"] for r in rec)
            norm = f"{mine / theirs:.2f}" if theirs == theirs and theirs else "-"
            lines.append(f"| {Path(d).name} | {seed_dir.name[5:]} | {last['labels_after']} | {last['agent_steps']} | "
                         f"{mine:.1f} | {theirs:.1f} | {norm} | {100_000 * agent / max(last['agent_steps'], 1):.0f} |")
            tree = seed_dir / "rounds" / f"{last['round']:03d}" / "tree.json"
            if tree.exists():
                nodes = node_weights(tree.read_text())
                trees.append(f"- {Path(d).name}, seed {seed_dir.name[5:]}: " + "; ".join(
                    f"node {k}: " + ", ".join(f"{n} {w:+.2f}" for n, w in ws) for k, ws in enumerate(nodes)))
    return "\n".join(lines + ["", "The last round's tree, each node's three largest weights:", ""] + trees) + "\n"


def main(argv=None):
    """``python -m ddt.rlhf run --env Hopper-v5 --teacher oracle --budget 1000 --out DIR``: one
    run with SB3 PPO on one environment (``--teacher none``: the ground-truth run), queries
    spread evenly over ``--steps`` agent steps (ten asking rounds and a last one);
    ``python -m ddt.rlhf report RUN... --ground-truth DIR``: the table."""
    import argparse
    p = argparse.ArgumentParser(prog="python -m ddt.rlhf", description=main.__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="one loop run (or the ground-truth run)")
    r.add_argument("--env", default="Hopper-v5")
    r.add_argument("--teacher", default="oracle", choices=TEACHERS + ("file", "none"))
    r.add_argument("--query", default="disagreement", choices=("random", "uncertain", "disagreement"))
    r.add_argument("--budget", type=int, default=1000)
    r.add_argument("--asking-rounds", type=int, default=10)
    r.add_argument("--steps", type=int, default=1_000_000)
    r.add_argument("--clip-len", type=int, default=50)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--eval-episodes", type=int, default=5)
    r.add_argument("--threads", type=int, default=1, help="torch threads (the measurements: 1)")
    r.add_argument("--out", required=True)
    q = sub.add_parser("report", help="the table over runs")
    q.add_argument("runs", nargs="+")
    q.add_argument("--ground-truth", required=True)
    a = p.parse_args(argv)
    if a.command == "run":
        _run_command(a)
    else:
        print(report(a.runs, a.ground_truth), end="")


if __name__ == "__main__":
    main()
