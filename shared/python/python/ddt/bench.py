"""How much the Python layer costs: ``python -m ddt.bench`` (from the repository root).

- batch: ``tree.reward`` on 1024 MNIST digits (the explorer's real samples, tiled) with the
  depth-4 MNIST 0-9 tree, against ddt-core's ``forward_batch`` timed inside Rust on the same
  array in the same process, in alternating rounds (a median of repeated calls each; the median
  over rounds); throughput ratio native time / Python time.
- single state: one ``tree.reward`` call on a CartPole state, minus the native
  ``forward_state`` time of the same state: the per-call overhead of the binding.
- VecEnv: seconds per ``step`` of 16 fixed-horizon CartPoles in SB3's ``DummyVecEnv``, bare and
  wrapped in ``ddt.sb3.RewardModelVecEnv``, in alternating rounds (needs stable-baselines3).

``--json`` prints one JSON object instead of the table.
"""
import argparse
import base64
import json
import os
import sys
import time

import numpy as np

from . import RewardTree, _ddt


def _digits(path, n):
    """n MNIST digits (n, 1, 28, 28) float32 in [0, 1], the explorer's samples tiled."""
    with open(path) as f:
        samples = json.load(f)["samples"]
    raw = [np.frombuffer(base64.urlsafe_b64decode(s["pixels"] + "=" * (-len(s["pixels"]) % 4)), np.uint8)
           for s in samples]
    digits = np.stack(raw).reshape(-1, 1, 28, 28).astype(np.float32) / 255.0
    return np.ascontiguousarray(digits[np.arange(n) % len(digits)])


def _median_seconds(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _per_call_seconds(fn, calls, rounds=5):
    """The fastest of ``rounds`` rounds of ``calls`` calls, per call."""
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def batch(trees, states, repeats, rounds=30):
    """Rounds alternate native and Python (``repeats`` calls each, their median), so drift in
    the machine's speed hits both alike; the result is the median over rounds of each."""
    tree = RewardTree.load(os.path.join(trees, "mnist-0-9.json"))
    x = _digits(os.path.join(trees, "..", "samples", "mnist-digits.json"), states)
    flat = x.reshape(states, -1)
    tree.reward(x)  # warm up
    native, python = [], []
    for _ in range(rounds):
        native.append(_ddt.native_batch_seconds(tree, flat, repeats))
        python.append(_median_seconds(lambda: tree.reward(x), repeats))
    n, p = float(np.median(native)), float(np.median(python))
    return {"tree": "mnist-0-9 (depth 4, 784 inputs)", "states": states, "rounds": rounds,
            "native_s": n, "python_s": p, "native_s_range": [min(native), max(native)],
            "python_s_range": [min(python), max(python)], "throughput_ratio": n / p,
            "throughput_ratio_best": min(native) / min(python)}


def single(trees, calls):
    tree = RewardTree.load(os.path.join(trees, "cartpole.json"))
    s = np.array([2.4, 0.05], np.float32)
    native = _ddt.native_state_seconds(tree, s, calls)
    python = _per_call_seconds(lambda: tree.reward(s), calls)
    return {"tree": "cartpole (depth 2, 2 features)", "calls": calls, "native_us": native * 1e6,
            "python_us": python * 1e6, "overhead_us": (python - native) * 1e6}


def vecenv(trees, steps, n_envs=16, rounds=15):
    try:
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError:
        return {"skipped": "stable-baselines3 is not installed (bash scripts/setup-sb3.sh)"}
    from .gym import FixedHorizonCartPole
    from .sb3 import RewardModelVecEnv
    tree = RewardTree.load(os.path.join(trees, "cartpole.json"))
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 2, size=(steps, n_envs))

    def per_step(venv):
        venv.seed(0)
        venv.reset()
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        return (time.perf_counter() - t0) / steps

    bare_env = DummyVecEnv([FixedHorizonCartPole for _ in range(n_envs)])
    wrapped_env = RewardModelVecEnv(DummyVecEnv([FixedHorizonCartPole for _ in range(n_envs)]), tree)
    bare, wrapped = [], []
    for _ in range(rounds):  # alternating, so drift in the machine's speed hits both alike
        bare.append(per_step(bare_env))
        wrapped.append(per_step(wrapped_env))
    b, w = float(np.median(bare)), float(np.median(wrapped))
    return {"n_envs": n_envs, "steps": steps, "rounds": rounds, "bare_us": b * 1e6,
            "wrapped_us": w * 1e6, "cost_us": (w - b) * 1e6, "ratio": w / b}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trees", default="www/trees", help="the bundled trees (www/trees)")
    p.add_argument("--states", type=int, default=1024)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--calls", type=int, default=200_000)
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    if not os.path.isfile(os.path.join(a.trees, "mnist-0-9.json")):
        sys.exit(f"ddt.bench: {a.trees}/mnist-0-9.json not found; run from the repository root or pass --trees")
    out = {"batch": batch(a.trees, a.states, a.repeats), "single": single(a.trees, a.calls),
           "vecenv": vecenv(a.trees, a.steps)}
    if a.json:
        print(json.dumps(out))
        return
    b, s, v = out["batch"], out["single"], out["vecenv"]
    print(f"batch reward, {b['tree']}, {b['states']} states ({b['rounds']} alternating rounds, each the median of {a.repeats} calls):")
    print(f"  native forward_batch {b['native_s'] * 1e3:.3f} ms (rounds {b['native_s_range'][0] * 1e3:.3f}-{b['native_s_range'][1] * 1e3:.3f}), "
          f"python tree.reward {b['python_s'] * 1e3:.3f} ms ({b['python_s_range'][0] * 1e3:.3f}-{b['python_s_range'][1] * 1e3:.3f}): "
          f"{100 * b['throughput_ratio']:.1f}% of native throughput (best round against best round: "
          f"{100 * b['throughput_ratio_best']:.1f}%)")
    print(f"single state, {s['tree']} (best of 5 rounds of {s['calls']} calls):")
    print(f"  native forward_state {s['native_us']:.3f} us, python tree.reward {s['python_us']:.3f} us: "
          f"overhead {s['overhead_us']:.3f} us per call")
    if "skipped" in v:
        print(f"VecEnv wrapper: skipped, {v['skipped']}")
    else:
        print(f"VecEnv wrapper, {v['n_envs']} fixed-horizon CartPoles in DummyVecEnv ({v['rounds']} alternating rounds of {v['steps']} steps, medians):")
        print(f"  bare {v['bare_us']:.1f} us per step, wrapped {v['wrapped_us']:.1f} us: "
              f"+{v['cost_us']:.1f} us per step ({v['ratio']:.2f}x)")


if __name__ == "__main__":
    main()
