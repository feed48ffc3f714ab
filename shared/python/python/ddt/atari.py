"""The Atari preprocessing of the ddt project, in one definition: the recorder
(``shared/python/python/ddt/record_atari.py``) writes datasets with it and ``ddt.gym.AtariPreprocessing``
feeds reward models with it, so a T-REX CNN or a sophisticated tree sees in RL the frames it was
trained on.

ALE v5 with frame skip 4 and sticky actions off, observed in grayscale (210x160); each frame is
resized to 84x84 by area averaging, the score area is set to 0 (Breakout: the top 10 rows;
BeamRider: the top 16 and the bottom 11), and kept as uint8. A state is a stack of the last 4
frames, oldest first, (C, H, W) = (4, 84, 84); at the start of an episode the first frame
stands in for the missing ones.
"""
import numpy as np

#: Per game: the ALE id and the masked score rows (top, bottom) of the 84x84 frame.
GAMES = {
    "breakout": {"id": "ALE/Breakout-v5", "mask": (10, 0)},
    "beamrider": {"id": "ALE/BeamRider-v5", "mask": (16, 11)},
}

#: Frames per state.
STACK = 4
#: Side of a preprocessed frame.
SIZE = 84

_weights = {}


def _area_weights(n_in, n_out):
    """(n_out, n_in): output pixel o averages the input it covers, by overlap length."""
    w = np.zeros((n_out, n_in), np.float32)
    scale = n_in / n_out
    for o in range(n_out):
        lo, hi = o * scale, (o + 1) * scale
        for i in range(int(lo), min(int(np.ceil(hi)), n_in)):
            w[o, i] = min(hi, i + 1) - max(lo, i)
        w[o] /= w[o].sum()
    return w


def resize_84(frame):
    """A (H, W) uint8 grayscale frame -> (84, 84) uint8 by area averaging."""
    frame = np.asarray(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame: expected a (H, W) grayscale frame, found shape {frame.shape}")
    key = frame.shape
    if key not in _weights:
        _weights[key] = (_area_weights(frame.shape[0], SIZE), _area_weights(frame.shape[1], SIZE))
    wr, wc = _weights[key]
    return np.clip(np.rint(wr @ frame.astype(np.float32) @ wc.T), 0, 255).astype(np.uint8)


def preprocess_frame(game, frame):
    """One ALE grayscale frame (210, 160) -> the (84, 84) uint8 frame of ``game``'s datasets."""
    if game not in GAMES:
        raise ValueError(f"game: expected one of {sorted(GAMES)}, found {game!r}")
    f = resize_84(frame)
    top, bottom = GAMES[game]["mask"]
    f[:top] = 0
    if bottom:
        f[SIZE - bottom:] = 0
    return f


def stack_frames(frames):
    """(T, 84, 84) frames of one episode -> (T, 4, 84, 84): at step t the frames t-3..t, oldest
    first, the first frame repeated before the episode starts."""
    frames = np.asarray(frames)
    idx = np.arange(len(frames))
    return np.stack([frames[np.maximum(idx - (STACK - 1) + c, 0)] for c in range(STACK)], axis=1)


class FrameStack:
    """The running stack of one environment: ``reset(frame)`` at an episode's start, then
    ``push(frame)`` per step; ``state`` is the (4, 84, 84) uint8 stack ``stack_frames`` gives
    at that step."""

    def __init__(self):
        self.state = np.zeros((STACK, SIZE, SIZE), np.uint8)

    def reset(self, frame):
        self.state[:] = frame
        return self.state.copy()

    def push(self, frame):
        self.state[:-1] = self.state[1:]
        self.state[-1] = frame
        return self.state.copy()
