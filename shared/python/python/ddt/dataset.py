"""Preference dataset files (``trainer/DATASETS.md``) from and to numpy arrays, with one call.

Reading and writing go through ddt-learn, the code ``ddt-train``, the browser and the label tab
use: a file this module writes has passed the same checks (every index, label and size) and
holds the same bytes ``ddt-train`` would write; a bad array raises ``ValueError`` naming the
tensor or field, what was expected and what was found. Writes are atomic (a temporary file, then
rename), so what was saved before stays intact when a write fails::

    import numpy as np, ddt
    ddt.write_dataset("mine.safetensors", {
        "observations": obs,                  # (N, F) float32, or (N, C, H, W) uint8 images
        "steps": np.arange(len(obs)),         # step -> observation row (int64)
        "snippets": snippets,                 # (S, 2) int64: (first step, length)
        "pairs": pairs,                       # (P, 2) int64: (snippet a, snippet b)
        "labels": labels,                     # (P,) float32: P(b preferred)
        "split": split,                       # (P,) uint8: 0 train, 1 validation (optional)
    }, {"environment": "mine", "source": "my recorder", "labeler": "people",
        "feature_names": ["speed", "angle"]})
    data = ddt.read_dataset("mine.safetensors")
    data.tensors["labels"], data.meta["environment"]

``meta`` needs ``environment``, ``source`` and ``labeler``; ``format`` and ``version`` are filled
in. Integer index arrays of another integer dtype are stored as int64.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, Mapping

import numpy as np

from . import _ddt

_TO_SAFETENSORS = {"float32": "F32", "float64": "F64", "uint8": "U8", "uint16": "U16",
                   "int32": "I32", "int64": "I64"}
_FROM_SAFETENSORS = {v: np.dtype(k) for k, v in _TO_SAFETENSORS.items()}
# Index tensors are int64 in the format; Python's default integer arrays may be int32.
_INDEX_TENSORS = {"steps", "snippets", "pairs"}


@dataclass(frozen=True)
class Dataset:
    """A dataset file as read: its tensors by name (numpy arrays) and its ``ddt`` metadata."""

    tensors: Dict[str, np.ndarray]
    meta: Dict[str, Any]

    @property
    def pairs(self) -> int:
        """The number of preference pairs."""
        return int(self.tensors["pairs"].shape[0])


def write_dataset(path: str | os.PathLike, tensors: Mapping[str, np.ndarray],
                  meta: Mapping[str, Any]) -> None:
    """Writes ``tensors`` and ``meta`` to ``path`` as a ddt preference dataset (see the module)."""
    raw = []
    for name, array in tensors.items():
        array = np.asarray(array)
        if name in _INDEX_TENSORS and array.dtype.kind in "iu" and array.dtype != np.int64:
            array = array.astype(np.int64)
        dtype = _TO_SAFETENSORS.get(str(array.dtype))
        if dtype is None:
            raise ValueError(f"{os.fspath(path)}: {name}: expected a dtype of "
                             f"{', '.join(_TO_SAFETENSORS)}, found {array.dtype}")
        array = np.ascontiguousarray(array).astype(array.dtype.newbyteorder("<"), copy=False)
        raw.append((name, dtype, list(array.shape), array.tobytes()))
    full = {"format": "ddt-preferences", "version": 1, **dict(meta)}
    _ddt.write_dataset_tensors(os.fspath(path), raw, json.dumps(full))


def read_dataset(path: str | os.PathLike) -> Dataset:
    """Reads and checks the dataset at ``path``; its tensors as numpy arrays (read-only)."""
    raw, meta = _ddt.read_dataset_tensors(os.fspath(path))
    tensors = {}
    for name, dtype, shape, data in raw:
        array = np.frombuffer(data, dtype=_FROM_SAFETENSORS[dtype].newbyteorder("<")).reshape(shape)
        tensors[name] = array
    return Dataset(tensors=tensors, meta=json.loads(meta))
