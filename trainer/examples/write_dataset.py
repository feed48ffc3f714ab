# Writes a ddt preference dataset from numpy arrays (no package beyond numpy).
import json, struct, sys
import numpy as np

def save(path, tensors, meta):
    """Writes `tensors` (name -> numpy array) and `meta` atomically: a temp file, then rename."""
    import os
    header, blobs, offset = {}, [], 0
    for name, array in tensors.items():
        blob = np.ascontiguousarray(array).tobytes()
        dtype = {"float32": "F32", "uint8": "U8", "int64": "I64"}[str(array.dtype)]
        header[name] = {"dtype": dtype, "shape": list(array.shape), "data_offsets": [offset, offset + len(blob)]}
        blobs.append(blob); offset += len(blob)
    header["__metadata__"] = {"ddt": json.dumps(meta)}
    text = json.dumps(header).encode(); text += b" " * (-len(text) % 8)
    with open(path + ".tmp", "wb") as f: f.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))
    os.replace(path + ".tmp", path)

if __name__ == "__main__":
    obs = np.random.default_rng(0).normal(size=(100, 2)).astype(np.float32)  # 100 states, 2 features
    save(sys.argv[1] if len(sys.argv) > 1 else "mine.safetensors", {
        "observations": obs,
        "steps": np.arange(100, dtype=np.int64),                            # step -> observation row
        "snippets": np.array([[10 * i, 10] for i in range(10)], dtype=np.int64),  # (offset, length)
        "pairs": np.array([[0, 1], [2, 3], [4, 5], [6, 7]], dtype=np.int64),      # (snippet a, snippet b)
        "labels": np.array([1.0, 0.0, 0.5, 1.0], dtype=np.float32),           # P(b preferred)
        "split": np.array([0, 0, 0, 1], dtype=np.uint8),                        # 0 train, 1 validation
    }, {"format": "ddt-preferences", "version": 1, "environment": "mine", "source": "my recorder",
        "labeler": "people", "feature_names": ["speed", "angle"]})
