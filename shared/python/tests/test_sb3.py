"""ddt.sb3 with Stable-Baselines3 (installed by the optional scripts/setup-sb3.sh)."""
import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (optional: bash scripts/setup-sb3.sh)")
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import ddt
import ddt.gym
import ddt.sb3
from conftest import REPO

CARTPOLE = REPO / "www" / "trees" / "cartpole.json"


def test_vecenv_rewards_equal_the_trees_on_the_reached_states():
    tree = ddt.RewardTree.load(CARTPOLE)
    venv = ddt.sb3.RewardModelVecEnv(
        DummyVecEnv([lambda: ddt.gym.FixedHorizonCartPole(horizon=7) for _ in range(3)]), tree)
    venv.seed(0)
    obs = venv.reset()
    finished = 0
    for t in range(20):
        obs, rewards, dones, infos = venv.step(np.array([t % 2, 1, 0]))
        for i in range(3):
            reached = infos[i]["terminal_observation"] if dones[i] else obs[i]
            assert rewards[i] == pytest.approx(float(tree.reward(reached[[0, 2]])), abs=0)
            assert infos[i]["true_reward"] == ddt.gym.cartpole_true_reward(reached[0], reached[2])
        finished += int(dones.sum())
    assert finished == 6  # 20 steps of 7-step episodes, 3 envs: 2 episodes each


def test_ppo_runs_through_the_wrapper():
    venv = ddt.sb3.RewardModelVecEnv(
        DummyVecEnv([lambda: ddt.gym.FixedHorizonCartPole(start="out") for _ in range(2)]), str(CARTPOLE))
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
