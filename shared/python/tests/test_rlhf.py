"""The RLHF loop in Python: ddt.RewardLoop's rounds (the teachers' answers against the true
returns of the queries it wrote, bad answers refused whole) and ddt.rlhf.run with an SB3 PPO
agent on the fixed-horizon CartPole for two asking rounds, end to end."""
import json

import numpy as np
import pytest

import ddt
import ddt.gym
import ddt.rlhf


def episodes(seed, n=4, t=40):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x = rng.uniform(-1, 1, (t, 2)).astype(np.float32)
        out.append((x, (x[:, 0] > 0).astype(np.float32)))
    return out


def test_the_oracle_answers_as_the_true_returns_say_and_bad_answers_change_nothing(tmp_path):
    loop = ddt.RewardLoop(["a", "b"], clip_len=10, per_round=6, query="uncertain", seed=3)
    loop.retrain()
    assert loop.propose(episodes(1), 40) == 6
    queries = tmp_path / "queries.safetensors"
    loop.write_queries(queries)
    pool = ddt.read_dataset(queries)
    returns = pool.tensors["snippet_returns"]
    a, b = pool.tensors["pairs"][:, 0], pool.tensors["pairs"][:, 1]
    # The oracle (B-Pref's rational teacher): 1 when the second clip's return is larger, 0 when
    # smaller, 0.5 for an exact tie.
    expected = [(i, 1.0 if returns[b[i]] > returns[a[i]] else 0.0 if returns[b[i]] < returns[a[i]] else 0.5) for i in range(6)]
    assert loop.simulate("oracle") == expected
    with pytest.raises(ValueError, match="a pair of the round's pool"):
        loop.add([(0, 1.0), (99, 1.0)], "bad")
    with pytest.raises(ValueError, match="a label in"):
        loop.add([(0, 1.5)], "bad")
    assert loop.answered == 0
    loop.add(expected, "oracle")
    assert loop.answered == 6
    with pytest.raises(ValueError, match="no proposal"):
        loop.simulate("oracle")  # the proposal was used
    with pytest.raises(ValueError, match="teacher"):
        ddt.RewardLoop(["a"]).simulate("sage")
    with pytest.raises(ValueError, match="query"):
        ddt.RewardLoop(["a"], query="best")


def test_two_rounds_of_ppo_on_cartpole_write_trees_and_records(tmp_path):
    records = ddt.rlhf.run(
        lambda: ddt.gym.FixedHorizonCartPole(start="in"), out=tmp_path / "loop",
        budgets=(5, 10), per_round=5, steps_per_round=512, clip_len=20, n_envs=2,
        algo_kwargs={"n_steps": 128, "batch_size": 64, "n_epochs": 2}, eval_episodes=2,
        episode_len=200, progress=None)
    assert [r["labels_after"] for r in records] == [0, 5, 10, 10]
    assert [r["asked"] for r in records] == [0, 5, 5, 0]
    assert records[-1]["agent_steps"] >= 3 * 512
    for r in records:
        assert 0.0 <= r["true_return"] <= 200.0
        tree = ddt.RewardTree.load(tmp_path / "loop" / "rounds" / f"{r['round']:03d}" / "tree.json")
        assert tree.input_spec["names"] == ["obs_0", "obs_1", "obs_2", "obs_3"]
    saved = json.loads((tmp_path / "loop" / "rounds.json").read_text())
    assert saved == records
    labels = ddt.read_dataset(tmp_path / "loop" / "state" / "labels.safetensors")
    assert len(labels.tensors["labels"]) == 10
    # A finished run resumed asks nothing more.
    again = ddt.rlhf.run(
        lambda: ddt.gym.FixedHorizonCartPole(start="in"), out=tmp_path / "loop",
        budgets=(5, 10), per_round=5, steps_per_round=512, clip_len=20, n_envs=2,
        algo_kwargs={"n_steps": 128, "batch_size": 64, "n_epochs": 2}, progress=None)
    assert again == records


def test_the_loop_runs_on_mujoco_hopper_for_a_few_thousand_steps(tmp_path):
    gymnasium = pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")  # scripts/setup-sb3.sh installs it for the test command
    ddt.rlhf.main(["run", "--env", "Hopper-v5", "--teacher", "mistake", "--budget", "20",
                   "--asking-rounds", "2", "--steps", "4096", "--eval-episodes", "1",
                   "--out", str(tmp_path / "hopper")])
    records = json.loads((tmp_path / "hopper" / "rounds.json").read_text())
    assert [r["labels_after"] for r in records] == [0, 10, 20, 20]
    tree = ddt.RewardTree.load(tmp_path / "hopper" / "rounds" / "003" / "tree.json")
    assert tree.input_spec["names"][5] == "torso_x_velocity"
    # Terminated episodes are padded to whole clips at reward 0, so a fall is a clip.
    labels = ddt.read_dataset(tmp_path / "hopper" / "state" / "labels.safetensors")
    assert set(labels.tensors["snippets"][:, 1]) == {50}
    assert gymnasium.make("Hopper-v5").spec.max_episode_steps == 1000
