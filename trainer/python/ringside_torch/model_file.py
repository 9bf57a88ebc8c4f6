"""Ringside's model file: one safetensors file holding the twelve weight tensors (`mann.NAMES`)
and the normalization (`norm.{x,g,y}.{mean,std}`), all float32, with the JSON model header
(format version, dims, the dataset header, the training settings, losses, every epoch, which
weights were kept) in its metadata under `ringside`. Written atomically."""

import json
import os
import struct
import tempfile

import numpy as np

from ringside_torch.mann import NAMES, shapes

MODEL_FORMAT_VERSION = 1


class ModelFileError(ValueError):
    """A file that is not a Ringside model; the message names the file and what is wrong."""


def read(path):
    """(header dict, {tensor name: float32 array}) of a model file."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ModelFileError(f"{path}: {e.strerror}") from e
    if len(data) < 8:
        raise ModelFileError(f"{path}: not a safetensors file (shorter than 8 bytes)")
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ModelFileError(f"{path}: not a safetensors file (header of {n} bytes past the end)")
    try:
        index = json.loads(data[8 : 8 + n])
        header = json.loads(index.pop("__metadata__")["ringside"])
    except (ValueError, KeyError, TypeError) as e:
        raise ModelFileError(f"{path}: no Ringside model header ({e})") from e
    body = data[8 + n :]
    tensors = {}
    for name, info in index.items():
        if info.get("dtype") != "F32":
            raise ModelFileError(f"{path}: tensor `{name}` is {info.get('dtype')}, not F32")
        start, end = info["data_offsets"]
        tensors[name] = np.frombuffer(body[start:end], dtype="<f4").reshape(info["shape"]).copy()
    d = header.get("dims", {})
    try:
        want = shapes(d["x"], d["g"], d["y"], d["hidden"], d["gating_hidden"], d["experts"])
    except KeyError as e:
        raise ModelFileError(f"{path}: header field `dims.{e.args[0]}` is missing") from e
    for name, shape in zip(NAMES, want):
        if name not in tensors:
            raise ModelFileError(f"{path}: tensor `{name}` is missing")
        if tuple(tensors[name].shape) != tuple(shape):
            raise ModelFileError(
                f"{path}: tensor `{name}` has shape {list(tensors[name].shape)}, the header needs {list(shape)}"
            )
    return header, tensors


def write(path, header, weights):
    """Writes `weights` ({name: array} of the twelve tensors) with the normalization of
    `header["dataset"]` and `header` itself, atomically (a temporary file beside `path`,
    synced, then renamed)."""
    tensors = [(name, np.ascontiguousarray(weights[name], dtype="<f4")) for name in NAMES]
    dataset = header["dataset"]
    for key in ("x", "g", "y"):
        for part in ("mean", "std"):
            tensors.append((f"norm.{key}.{part}", np.asarray(dataset[f"{key}_norm"][part], dtype="<f4")))
    index = {"__metadata__": {"ringside": json.dumps(header)}}
    offset = 0
    for name, array in tensors:
        index[name] = {
            "dtype": "F32",
            "shape": list(array.shape),
            "data_offsets": [offset, offset + array.nbytes],
        }
        offset += array.nbytes
    head = json.dumps(index, separators=(",", ":")).encode()
    head += b" " * (-len(head) % 8)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".ringside-", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(struct.pack("<Q", len(head)))
            f.write(head)
            for _, array in tensors:
                f.write(array.tobytes())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
