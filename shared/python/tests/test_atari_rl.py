"""ddt.atari_rl (A2C on Atari with ddt rewards): its reward wrappers and a tiny
run that checkpoints, resumes and writes its cell. Needs the optional ale-py (setup-atari.sh)
and Stable-Baselines3 with OpenCV (setup-sb3.sh)."""
import json

import numpy as np
import pytest

for module, script in (("ale_py", "setup-atari.sh"), ("stable_baselines3", "setup-sb3.sh"), ("cv2", "setup-sb3.sh"),
                       ("threadpoolctl", "setup-sb3.sh")):
    pytest.importorskip(module, reason=f"{module} is not installed (optional: bash scripts/{script})")

import ddt
from ddt import atari
from conftest import REPO

TREE = REPO / "www" / "trees" / "atari-breakout.json"


def load_script():
    from ddt import atari_rl  # python -m ddt.atari_rl
    return atari_rl


def test_stacks_are_the_recorders_frames_and_continue_across_lost_lives():
    rl = load_script()
    env = rl.make_env("breakout", seed=3, rank=0, clip_reward=True)()  # reset once, a new game
    ale = env.unwrapped.ale
    _, _, _, _, info = env.step(1)
    stack = info["ddt_stack"]
    assert stack.shape == (4, 84, 84) and stack.dtype == np.uint8
    lost_lives = games = 0
    for t in range(5000):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        new = info["ddt_stack"]
        assert (new[-1] == atari.preprocess_frame("breakout", ale.getScreenGrayscale())).all()
        assert (new[:-1] == stack[1:]).all(), f"step {t}: the stack shifts by one frame"
        stack = new
        if terminated or truncated:
            game_over = ale.game_over()
            _, info = env.reset()
            if game_over:
                games += 1
                first = info["ddt_stack"]
                assert all((first[c] == first[-1]).all() for c in range(4)), "a new game repeats its first frame"
                break
            lost_lives += 1
            assert (info["ddt_stack"][:-1] == stack[1:]).all(), "a lost life continues the stack"
            stack = info["ddt_stack"]
    assert lost_lives >= 1 and games == 1, (lost_lives, games)


def test_threads_caps_torch_opencv_and_every_blas_pool():
    rl = load_script()
    import cv2
    import threadpoolctl
    import torch
    before = (torch.get_num_threads(), cv2.getNumThreads(), threadpoolctl.threadpool_info())
    try:
        threadpoolctl.threadpool_limits(2)  # so the test fails on a 1-core machine too if nothing is capped
        torch.set_num_threads(2)
        cv2.setNumThreads(2)
        rl.limit_threads(1)
        pools = threadpoolctl.threadpool_info()
        assert any(p["internal_api"] == "openblas" for p in pools), "numpy's OpenBLAS is among the pools"
        assert [p["num_threads"] for p in pools] == [1] * len(pools), pools
        assert torch.get_num_threads() == 1 and cv2.getNumThreads() == 1
    finally:
        torch.set_num_threads(before[0])
        cv2.setNumThreads(before[1])
        threadpoolctl.threadpool_limits(max(p["num_threads"] for p in before[2]))


def test_learned_rewards_are_the_trees_of_the_reached_stacks():
    rl = load_script()

    class Args:
        game, reward, model = "breakout", "soft", str(TREE)

    venv, learned = rl.make_venv(Args, 2, seed=1)
    tree = ddt.load(TREE)
    venv.reset()
    for _ in range(10):
        _, rewards, _, infos = venv.step(np.array([1, 3]))
        for r, info in zip(rewards, infos):
            assert r == pytest.approx(float(tree.reward(info["ddt_stack"])), abs=1e-6)
            assert "true_reward" in info
    assert learned.seconds > 0
    venv.close()


def test_a_tiny_run_checkpoints_resumes_and_writes_its_cell(tmp_path, monkeypatch, capsys):
    rl = load_script()
    base = ["ddt.atari_rl", "run", "--reward", "argmax", "--model", str(TREE), "--out", str(tmp_path),
            "--eval-episodes", "1", "--checkpoint-every", "80", "--threads", "1"]
    monkeypatch.setattr("sys.argv", base + ["--steps", "80"])
    rl.main()
    cell_path = tmp_path / "cells" / "breakout__atari-breakout__argmax__seed0.json"
    first = json.loads(cell_path.read_text())
    assert first["steps"] == 80 and first["eval"]["episodes"] == 1
    assert first["reward_label"] == "penalised tree argmax"
    assert 0.0 < first["reward_share"] < 1.0
    # Asked for more steps, a finished cell continues from its checkpoint (and is replaced).
    monkeypatch.setattr("sys.argv", base + ["--steps", "160"])
    rl.main()
    assert "continuing from step 80" in capsys.readouterr().err
    second = json.loads(cell_path.read_text())
    assert second["steps"] == 160 and second["seconds"] > first["seconds"]
    # A cell with the steps asked for is not run again.
    rl.main()
    assert "done (160 steps), skipped" in capsys.readouterr().err
    # Without its checkpoint, a longer run is refused with the way out named.
    (tmp_path / "checkpoints" / "breakout__atari-breakout__argmax__seed0.zip").unlink()
    monkeypatch.setattr("sys.argv", base + ["--steps", "240"])
    with pytest.raises(SystemExit) as refused:
        rl.main()
    assert "delete the cell to start again" in str(refused.value)


def test_rows_are_named_from_the_model_files_not_their_names(tmp_path):
    rl = load_script()
    cnn = tmp_path / "trex-cnn.json"  # no "model.json", no "nopenalty": only the content says what it is
    cnn.write_text(json.dumps({"format": "ddt-train-model", "version": 1,
                               "model": {"kind": "burn", "config": {"model": "cnn"}, "params": []}}))
    unpenalised = tmp_path / "breakout-tree.json"
    tree = json.loads(TREE.read_text())
    tree["metadata"]["training"]["penalty_lambda"] = 0.0
    unpenalised.write_text(json.dumps(tree))
    assert rl.reward_label("soft", str(cnn)) == "T-REX CNN"
    assert rl.reward_label("argmax", str(TREE)) == "penalised tree argmax"
    assert rl.reward_label("soft", str(unpenalised)) == "tree soft"
    assert rl.reward_label("true", None) == "ground truth (clipped)"
    bare = tmp_path / "bare-tree.json"  # a tree file without training metadata: no penalty known
    bare.write_text(json.dumps({**tree, "metadata": {"training": None}}))
    assert rl.reward_label("soft", str(bare)) == "tree soft"
    with pytest.raises(SystemExit, match="cannot read the reward model"):
        rl.reward_label("soft", str(tmp_path / "gone.json"))


def test_the_report_puts_the_papers_row_beside_the_cells_and_draws_their_curves(tmp_path):
    rl = load_script()
    cells = tmp_path / "cells"
    cells.mkdir()
    # Training games ending at steps 100, 200, ..., 2000 with scores 1, 2, 0, 1, 2, 0, ...
    curve = [[k * 100, float(k % 3)] for k in range(1, 21)]
    for name, reward, model, label, returns in (
        ("breakout__true__seed0", "true", None, None, [0.0, 2.0, 4.0, 6.0]),
        ("breakout__atari-breakout__soft__seed1", "soft", "www/trees/atari-breakout.json", None, [1.0, 1.0, 3.0, 3.0]),
        ("breakout__atari-breakout__soft__seed0", "soft", "www/trees/atari-breakout.json", None, [0.0, 2.0, 2.0, 4.0]),
        ("breakout__trex-cnn__soft__seed0", "soft", "gone/trex-cnn.json", "T-REX CNN", [5.0, 5.0, 5.0, 5.0]),
    ):
        cell = {"game": "breakout", "reward": reward, "model": model, "seed": int(name[-1]), "steps": 2000,
                "eval": {"returns": returns, "mean": float(np.mean(returns)), "std": float(np.std(returns)),
                         "iqm": rl.iqm(returns), "episodes": 4},
                "curve": curve, "seconds": 10.0,
                "reward_seconds": 2.5 if model else 0.0, "reward_share": 0.25 if model else 0.0,
                "steps_per_second": 200.0}
        if label:
            cell["reward_label"] = label  # written by run: the model file is not read again
        (cells / f"{name}.json").write_text(json.dumps(cell))
    assert rl.scores_per_interval(json.loads((cells / "breakout__true__seed0.json").read_text()), every=500) == \
        pytest.approx([(1 + 2 + 0 + 1 + 2) / 5, (0 + 1 + 2 + 0 + 1) / 5, (2 + 0 + 1 + 2 + 0) / 5, (1 + 2 + 0 + 1 + 2) / 5])
    rl.report(type("Args", (), {"out": str(tmp_path)})())
    text = (tmp_path / "report.md").read_text()
    # The penalised tree's soft reward: the paper's 83.5 (29.3) beside ours, 2.0 (1.0), IQM 2.0.
    assert "| penalised tree soft, seed 1 | 83.5 (29.3) | 2,000 | 2.0 (1.0), 2.0 over 4 | 200 | 25% |" in text
    assert "| ground truth (clipped), seed 0 | - | 2,000 | 3.0 (2.2), 3.0 over 4 | 200 | 0% |" in text
    assert "| T-REX CNN, seed 0 | 58.3 (48.9) | 2,000 | 5.0 (0.0), 5.0 over 4 | 200 | 25% |" in text
    # Its two seeds pooled: games 0,1,1,2,2,3,3,4: mean 2.0, std sqrt(12/8) = 1.22, IQM of 1,2,2,3 = 2.0;
    # a reward with one seed has no pooled row.
    assert "| penalised tree soft | 2,000 | 2 | 2.0 (1.2), 2.0 over 8 | 2.0 (seed 0), 2.0 (seed 1) |" in text
    assert "| T-REX CNN | 2,000 |" not in text
    assert "Not run yet: tree soft, tree argmax, penalised tree argmax." in text
    # Rows in the paper's order, the ground truth first.
    assert text.index("| ground truth") < text.index("| penalised tree soft") < text.index("| T-REX CNN")
    # In 100k-step intervals all 20 games (steps 100-2000) fall in the first.
    assert "| cell | 100k |" in text and f"| ground truth (clipped), seed 0 | {np.mean([k % 3 for k in range(1, 21)]):.2f} |" in text
    # One curve per reward: the two penalised-soft seeds as one.
    curves = rl.mean_curves([json.loads(p.read_text()) for p in sorted(cells.glob("*.json"))], window=4)
    assert sorted((label, seeds) for label, seeds, _, _ in curves) == \
        [("T-REX CNN", 1), ("ground truth (clipped)", 1), ("penalised tree soft", 2)]
    import cv2
    png = cv2.imread(str(tmp_path / "learning-curves.png"))
    assert png.shape == (420, 1140, 3) and (png != 255).any()


def test_a_rewards_curve_is_the_mean_of_its_seeds_running_means():
    rl = load_script()
    # Seed 0 scores 1 in every game, seed 1 scores 3 (games every 100 steps, to 1000 and 800):
    # running means over 2 games stay 1 and 3, so the mean curve is 2 from step 200 to 800.
    cells = [{"reward": "true", "model": None, "seed": seed, "steps": 1000,
              "curve": [[100 * (k + 1), score] for k in range(last)]}
             for seed, score, last in ((0, 1.0, 10), (1, 3.0, 8))]
    [(label, seeds, steps, score)] = rl.mean_curves(cells, window=2)
    assert (label, seeds) == ("ground truth (clipped)", 2)
    assert steps[0] == 200 and steps[-1] == 800 and len(steps) == 500
    assert np.allclose(score, 2.0)
