"""ddt.gym: the fixed-horizon CartPole, the reward wrapper, the Atari preprocessing."""
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is installed by scripts/setup.sh")
import ddt
import ddt.atari
import ddt.gym
from conftest import REPO

CARTPOLE = REPO / "www" / "trees" / "cartpole.json"


def test_fixed_horizon_cartpole_runs_200_steps_and_counts_the_true_reward():
    env = ddt.gym.FixedHorizonCartPole()
    obs, _ = env.reset(seed=0)
    assert np.all(np.abs(obs) <= 0.05)
    ret, steps = 0.0, 0
    while True:
        obs, r, terminated, truncated, _ = env.step(1)  # always push right: leaves the track
        ret, steps = ret + r, steps + 1
        assert not terminated
        assert r == ddt.gym.cartpole_true_reward(obs[0], obs[2])
        if truncated:
            break
    assert steps == 200
    assert 0 < ret < 200  # on the track and upright at first, then neither


def test_the_dynamics_are_gymnasiums_worked_by_hand():
    # From rest, push right: temp = 10/1.1, theta_acc = -9.0909091/0.6212121 = -14.634146,
    # x_acc = 9.0909091 + 0.05 * 14.634146 / 1.1 = 9.7560976 (as trainer/src/env/cartpole.rs).
    env = ddt.gym.FixedHorizonCartPole()
    env.reset(seed=0)
    env.unwrapped.state = np.zeros(4)
    obs, *_ = env.step(1)
    np.testing.assert_allclose(obs, [0.0, 0.19512195, 0.0, -0.29268293], atol=1e-7)


def test_the_edge_start_and_gym_make():
    env = gymnasium.make("ddt/CartPoleFixedHorizon-v0", start="out")
    xs = [env.reset(seed=s)[0][0] for s in range(50)]
    assert all(2.35 <= x <= 2.45 for x in xs) and np.std(xs) > 0.01
    with pytest.raises(ValueError, match="start: expected 'in' or 'out'"):
        ddt.gym.FixedHorizonCartPole(start="edge")


def test_reward_wrapper_uses_the_trees_features_and_keeps_the_true_reward():
    tree = ddt.RewardTree.load(CARTPOLE)
    env = ddt.gym.RewardModelWrapper(ddt.gym.FixedHorizonCartPole(start="out"), CARTPOLE)
    np.testing.assert_array_equal(env.features, [0, 2])
    obs, _ = env.reset(seed=3)
    for t in range(30):
        obs, r, _, _, info = env.step(t % 2)
        assert r == pytest.approx(float(tree.reward(obs[[0, 2]])), abs=0)
        assert info["true_reward"] == ddt.gym.cartpole_true_reward(obs[0], obs[2])
    argmax = ddt.gym.RewardModelWrapper(ddt.gym.FixedHorizonCartPole(), tree, mode="argmax")
    obs, _ = argmax.reset(seed=0)
    obs, r, *_ = argmax.step(0)
    assert r == float(tree.reward(obs[[0, 2]], mode="argmax"))


def test_reward_wrapper_on_gymnasiums_own_cartpole_and_a_baseline():
    run = REPO / "docs" / "reproduction" / "paper" / "runs" / "train__cartpole-data1__mlp"
    model = ddt.load(run)
    env = ddt.gym.RewardModelWrapper(gymnasium.make("CartPole-v1"), model)
    obs, _ = env.reset(seed=0)
    obs, r, *_ = env.step(0)
    assert r == pytest.approx(float(model.reward(obs[[0, 2]])), abs=0)
    with pytest.raises(ValueError, match="pass features="):
        ddt.gym.RewardModelWrapper(gymnasium.make("MountainCar-v0"), model)


def test_frame_preprocessing_by_hand():
    # A constant frame stays constant after area averaging; the score rows are masked.
    frame = np.full((210, 160), 100, np.uint8)
    f = ddt.atari.preprocess_frame("beamrider", frame)
    assert f.shape == (84, 84) and f.dtype == np.uint8
    assert (f[:16] == 0).all() and (f[-11:] == 0).all() and (f[16:-11] == 100).all()
    # Area averaging of a 2:1 column step: output column o covers input columns 160/84 * [o, o+1).
    frame = np.zeros((210, 160), np.uint8)
    frame[:, 80:] = 255
    f = ddt.atari.resize_84(frame)
    assert (f[:, :42] == 0).all() and (f[:, 42:] == 255).all()
    with pytest.raises(ValueError, match="game: expected one of"):
        ddt.atari.preprocess_frame("pong", frame)


def test_frame_stack_equals_the_recorders_stacking():
    frames = np.random.default_rng(0).integers(0, 256, size=(7, 84, 84), dtype=np.uint8)
    stacks = ddt.atari.stack_frames(frames)
    live = ddt.atari.FrameStack()
    got = [live.reset(frames[0])] + [live.push(f) for f in frames[1:]]
    np.testing.assert_array_equal(np.stack(got), stacks)
    np.testing.assert_array_equal(stacks[1], [frames[0], frames[0], frames[0], frames[1]])


class FakeAle(gymnasium.Env):
    """Grayscale 210x160 frames whose level is the step count."""
    observation_space = gymnasium.spaces.Box(0, 255, (210, 160), np.uint8)
    action_space = gymnasium.spaces.Discrete(4)

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return np.zeros((210, 160), np.uint8), {}

    def step(self, action):
        self.t += 1
        return np.full((210, 160), 10 * self.t, np.uint8), 1.0, False, False, {}


def test_atari_wrapper_feeds_an_image_tree_the_datasets_stacks():
    tree = ddt.RewardTree.load(REPO / "www" / "trees" / "atari-breakout.json")
    env = ddt.gym.RewardModelWrapper(ddt.gym.AtariPreprocessing(FakeAle(), "breakout"), tree)
    assert env.features is None
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, r, _, _, info = env.step(0)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8
    assert [int(obs[c, 50, 50]) for c in range(4)] == [20, 30, 40, 50]
    assert (obs[:, :10] == 0).all()
    assert r == pytest.approx(float(tree.reward(obs)), abs=0) and info["true_reward"] == 1.0
