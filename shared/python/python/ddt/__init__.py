"""ddt: interpretable reward trees learned from preferences, in Python.

Load any reward model the ddt project writes and evaluate it on numpy arrays with the very code
the ``ddt-train`` command line and the browser explorer run (ddt-core and ddt-learn, in Rust)::

    import numpy as np, ddt
    tree = ddt.RewardTree.load("www/trees/cartpole.json")
    obs = np.array([[0.0, 0.0], [2.4, 0.1]], np.float32)   # (N, F): cart position, pole angle
    tree.reward(obs)                    # soft reward, float32 (N,)
    tree.reward(obs, mode="argmax")     # the most likely leaf's reward
    tree.routing(obs)                   # p(left) per node, (N, nodes)
    tree.path_probabilities(obs)        # (N, leaves), rows sum to 1
    tree.leaf(obs)                      # argmax leaf, int64 (N,)
    model = ddt.load("runs/cartpole-mlp")   # a tree, a baseline's model.json, or a run dir
    ddt.write_dataset("mine.safetensors", tensors, meta)   # a preference dataset, checked
    ddt.read_dataset("mine.safetensors").tensors["labels"]

Feature trees take (N, F) float32 or float64; image trees (N, C, H, W) uint8 (levels 0..255
mapped onto the input spec's ``value_range``) or floats already in that range; one state without
the batch axis returns a Python float. Wrong shapes and dtypes raise ``ValueError`` naming what
was expected and what was found; so does a state holding NaN (its reward would be NaN).

Submodules: ``ddt.gym`` (gymnasium wrappers: the learned reward in place of the environment's,
the paper's fixed-horizon CartPole, the Atari preprocessing of the project's recorder),
``ddt.sb3`` (a Stable-Baselines3 ``VecEnvWrapper``), ``ddt.rlhf`` (the RLHF loop with an SB3
agent on any gymnasium environment, ``ddt.RewardLoop`` its rounds), ``ddt.atari`` (the preprocessing itself) and
``ddt.bench`` (``python -m ddt.bench``).
"""
from ._ddt import RewardLoop, RewardModel, RewardTree, load
from .dataset import Dataset, read_dataset, write_dataset

__all__ = ["Dataset", "RewardLoop", "RewardModel", "RewardTree", "load", "read_dataset", "write_dataset"]
