"""gymnasium wrappers: a ddt reward model in place of an environment's reward, the paper's
fixed-horizon CartPole, and the Atari preprocessing of the project's datasets.

    import ddt, ddt.gym
    env = ddt.gym.FixedHorizonCartPole(start="out")          # 200 steps from the track's edge
    env = ddt.gym.RewardModelWrapper(env, ddt.load("www/trees/cartpole.json"))
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(1)   # reward: the tree's soft reward
    info["true_reward"]                                      # the environment's own reward

Every wrapper keeps the observation as the environment gives it; the reward model reads the
features its input spec names (a CartPole tree reads cart position and pole angle out of the
4-value state) or the whole image stack.
"""
import numpy as np
import gymnasium
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from . import atari

#: The names of CartPole's state variables, in gymnasium's order (the trainer's names too).
CARTPOLE_NAMES = ("cart_position", "cart_velocity", "pole_angle", "pole_angular_velocity")
#: The paper's episode length.
HORIZON = 200
#: The true reward's limits: |x| <= 2.4 and |theta| <= 12 degrees.
X_THRESHOLD = 2.4
THETA_THRESHOLD = 12 * 2 * np.pi / 360
#: The out-of-distribution start: the cart at x uniform in [2.35, 2.45].
EDGE_START = (2.35, 2.45)


def cartpole_true_reward(x, theta):
    """1.0 while the cart is on the track (|x| <= 2.4) and the pole within 12 degrees, else 0.0:
    the per-state reward whose 200-step sum is the true return ddt-train reports."""
    return 1.0 if abs(x) <= X_THRESHOLD and abs(theta) <= THETA_THRESHOLD else 0.0


class FixedHorizonCartPole(gymnasium.Wrapper):
    """The paper's CartPole: gymnasium's CartPole-v1 dynamics, exactly ``horizon`` (200) steps,
    never terminating early; reward 1 per state inside the limits, else 0, so an episode's
    return counts the states (after each of the 200 actions) that are on the track with the
    pole up, as ``ddt-train rl cartpole`` counts it.

    ``start="in"``: every state variable uniform in [-0.05, 0.05] (gymnasium's start);
    ``start="out"``: the same with the cart at x uniform in [2.35, 2.45], the track's edge.
    """

    observation_names = CARTPOLE_NAMES

    def __init__(self, env=None, start="in", horizon=HORIZON):
        if start not in ("in", "out"):
            raise ValueError(f"start: expected 'in' or 'out', found {start!r}")
        if horizon < 1:
            raise ValueError(f"horizon: expected at least 1 step, found {horizon}")
        env = CartPoleEnv() if env is None else env
        if not isinstance(env.unwrapped, CartPoleEnv):
            raise ValueError(f"env: expected a gymnasium CartPole environment, found {env.unwrapped!r}")
        super().__init__(env)
        self.start, self.horizon, self.t = start, horizon, 0

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        base = self.env.unwrapped
        if self.start == "out":
            state = np.array(base.state, dtype=np.float64)
            state[0] = base.np_random.uniform(*EDGE_START)
            base.state = state
            obs = state.astype(np.float32)
        self.t = 0
        return obs, info

    def step(self, action):
        obs, _, _, _, info = self.env.step(action)
        base = self.env.unwrapped
        base.steps_beyond_terminated = None  # the episode goes on past the limits, silently
        self.t += 1
        x, _, theta, _ = base.state
        return obs, cartpole_true_reward(x, theta), False, self.t >= self.horizon, info


def make_fixed_horizon_cartpole(start="in", horizon=HORIZON, render_mode=None):
    """``gymnasium.make("ddt/CartPoleFixedHorizon-v0", start="out")`` builds this."""
    return FixedHorizonCartPole(CartPoleEnv(render_mode=render_mode), start=start, horizon=horizon)


gymnasium.register("ddt/CartPoleFixedHorizon-v0", entry_point=make_fixed_horizon_cartpole)


def observation_names(env):
    """The names of an environment's observation values, where known (CartPole's state), else
    None."""
    try:
        return tuple(env.get_wrapper_attr("observation_names"))
    except AttributeError:
        pass
    return CARTPOLE_NAMES if isinstance(env.unwrapped, CartPoleEnv) else None


def reward_model(model, mode):
    """(the model, the mode) checked: ``model`` a ``ddt.RewardTree``, ``ddt.RewardModel`` or a
    path ``ddt.load`` opens; ``mode`` "soft" or "argmax"."""
    from . import load
    if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__"):
        model = load(model)
    if mode not in ("soft", "argmax"):
        raise ValueError(f"mode: expected 'soft' or 'argmax', found {mode!r}")
    return model, mode


def feature_indices(model, obs_shape, names=None, features=None):
    """Which observation values ``model`` reads: None for all of them (an image model, or a
    feature model as wide as the observation), else an index array.

    ``features``: the caller's choice (indices or names); else the model's input names looked
    up in ``names``, the environment's observation names."""
    spec = model.input_spec
    if features is not None:
        idx = [names.index(f) if isinstance(f, str) and names and f in names else f for f in features]
        bad = [f for f in idx if not isinstance(f, (int, np.integer))]
        if bad:
            raise ValueError(f"features: expected indices or names among {names}, found {bad}")
        return np.asarray(idx, dtype=np.intp)
    if spec["kind"] == "image":
        return None
    wanted = spec["names"]
    if names is not None and all(n in names for n in wanted):
        return np.asarray([names.index(n) for n in wanted], np.intp)
    generic = all(n == f"feature_{j}" for j, n in enumerate(wanted))
    if generic and obs_shape == (len(wanted),):
        return None  # a model with no feature names, as wide as the observation
    raise ValueError(
        f"features: the model reads {wanted}, which the observation (shape {obs_shape}, names "
        f"{names}) does not name; pass features=[indices] to say which values it reads")


class RewardModelWrapper(gymnasium.Wrapper):
    """Replaces the reward by ``model``'s reward of the new observation (``mode`` "soft" or, for
    trees, "argmax") and keeps the environment's own in ``info["true_reward"]``.

    ``model``: a ``ddt.RewardTree``, a ``ddt.RewardModel`` or a path ``ddt.load`` opens.
    ``features``: the observation values the model reads, by index or name; by default the
    names of the model's input spec (CartPole: cart position and pole angle)."""

    def __init__(self, env, model, mode="soft", features=None):
        super().__init__(env)
        self.model, self.mode = reward_model(model, mode)
        self.features = feature_indices(self.model, env.observation_space.shape,
                                        observation_names(env), features)

    def learned_reward(self, obs):
        """The model's reward of one observation."""
        obs = np.asarray(obs)
        return float(self.model.reward(obs if self.features is None else obs[self.features], mode=self.mode))

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info, true_reward=reward)
        return obs, self.learned_reward(obs), terminated, truncated, info


class AtariPreprocessing(gymnasium.Wrapper):
    """ALE grayscale frames (210, 160) -> the (4, 84, 84) uint8 stacks of the project's Atari
    datasets (``ddt.atari``: area-average resize, score area masked, the last 4 frames).
    Build the ALE environment as the recorder does, or use ``make_atari``.

    The resize is two float32 matrix products in numpy's BLAS. With many environments on few
    cores, cap that pool (``threadpoolctl.threadpool_limits(1)`` or ``OPENBLAS_NUM_THREADS=1``):
    an uncapped OpenBLAS spins against the other work (``shared/python/python/ddt/atari_rl.py``'s A2C ran
    at under 57 steps/s beside one busy core, 303 capped)."""

    def __init__(self, env, game):
        super().__init__(env)
        if game not in atari.GAMES:
            raise ValueError(f"game: expected one of {sorted(atari.GAMES)}, found {game!r}")
        shape = env.observation_space.shape
        if len(shape) != 2:
            raise ValueError(f"env: expected grayscale frames (obs_type='grayscale'), found observations of shape {shape}")
        self.game, self.stack = game, atari.FrameStack()
        self.observation_space = gymnasium.spaces.Box(0, 255, (atari.STACK, atari.SIZE, atari.SIZE), np.uint8)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self.stack.reset(atari.preprocess_frame(self.game, obs)), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self.stack.push(atari.preprocess_frame(self.game, obs)), reward, terminated, truncated, info


def make_atari(game, **kwargs):
    """The recorder's ALE environment for ``game`` ("breakout", "beamrider"): v5, frame skip 4,
    sticky actions off, grayscale, wrapped in ``AtariPreprocessing``. Needs ale-py
    (``bash scripts/setup-atari.sh``)."""
    import ale_py
    gymnasium.register_envs(ale_py)
    env = gymnasium.make(atari.GAMES[game]["id"], obs_type="grayscale", frameskip=4,
                         repeat_action_probability=0.0, **kwargs)
    return AtariPreprocessing(env, game)
