"""A Stable-Baselines3 ``VecEnvWrapper`` that rewards every environment of a vector env with a
ddt reward model in one batched call per step.

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    import ddt, ddt.gym, ddt.sb3
    venv = make_vec_env(lambda: ddt.gym.FixedHorizonCartPole(start="out"), n_envs=5)
    venv = ddt.sb3.RewardModelVecEnv(venv, ddt.load("www/trees/cartpole.json"))
    PPO("MlpPolicy", venv).learn(10_000)

The reward of step t is the model's reward of the state the action led to: for an environment
that just finished its episode that is ``infos[i]["terminal_observation"]``, not the reset
observation SB3 returns in its place. The environment's own reward stays in
``infos[i]["true_reward"]``. Needs stable-baselines3 (``bash scripts/setup-sb3.sh``).
"""
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from .gym import CARTPOLE_NAMES, feature_indices, reward_model


def _observation_names(venv):
    try:
        return tuple(venv.get_attr("observation_names", indices=[0])[0])
    except AttributeError:
        pass
    spec = venv.get_attr("spec", indices=[0])[0]
    return CARTPOLE_NAMES if spec is not None and spec.id.startswith("CartPole") else None


class RewardModelVecEnv(VecEnvWrapper):
    """``venv`` with each step's rewards replaced by ``model``'s (a ``ddt.RewardTree``,
    ``ddt.RewardModel`` or a path), ``mode`` "soft" or "argmax"; ``features`` as in
    ``ddt.gym.RewardModelWrapper``."""

    def __init__(self, venv, model, mode="soft", features=None):
        super().__init__(venv)
        self.model, self.mode = reward_model(model, mode)
        self.features = feature_indices(self.model, venv.observation_space.shape,
                                        _observation_names(venv), features)

    def reset(self):
        return self.venv.reset()

    def learned_rewards(self, obs):
        """The model's rewards of a batch of observations (n_envs, ...), one call."""
        obs = np.asarray(obs)
        return self.model.reward(obs if self.features is None else obs[:, self.features], mode=self.mode)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        reached = obs
        finished = np.flatnonzero(dones)
        if len(finished):
            reached = np.array(obs, copy=True)
            for i in finished:
                reached[i] = infos[i]["terminal_observation"]
        learned = np.asarray(self.learned_rewards(reached), dtype=np.float32)
        for info, r in zip(infos, rewards):
            info["true_reward"] = float(r)
        return obs, learned, dones, infos
