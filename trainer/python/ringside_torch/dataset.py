"""A Ringside dataset folder (`ringside dataset` makes it), memory-mapped: the six `.npy`
matrices are never loaded whole, and each batch is gathered and normalized with the
header's statistics as Ringside does, `(v - mean) / std` in float32."""

import json
import os

import numpy as np

FILES = {
    "train": ("X_train.npy", "G_train.npy", "Y_train.npy"),
    "validation": ("X_val.npy", "G_val.npy", "Y_val.npy"),
}


class DatasetError(ValueError):
    """A dataset folder that cannot be trained on; the message names the file and field."""


class Split:
    """One split's X, G and Y rows, memory-mapped, with their normalization."""

    def __init__(self, matrices, norms):
        self.matrices = matrices
        self.norms = norms

    def __len__(self):
        return self.matrices[0].shape[0]

    def gather(self, rows):
        """The normalized X, G, Y of `rows` (an index array or a slice), float32."""
        return tuple(
            (np.asarray(m[rows], dtype=np.float32) - mean) / std
            for m, (mean, std) in zip(self.matrices, self.norms)
        )


class DatasetFolder:
    """The folder's header (`header.json`, kept as read: it goes into the model file) and its
    two splits."""

    def __init__(self, path):
        self.path = path
        header_path = os.path.join(path, "header.json")
        try:
            with open(header_path, encoding="utf-8") as f:
                self.header = json.load(f)
        except OSError as e:
            raise DatasetError(f"{header_path}: {e.strerror}") from e
        except json.JSONDecodeError as e:
            raise DatasetError(f"{header_path}: not JSON: {e}") from e
        widths = []
        norms = []
        for key, norm in (("x_columns", "x_norm"), ("g_columns", "g_norm"), ("y_columns", "y_norm")):
            columns = self.header.get(key)
            if not isinstance(columns, list) or not columns:
                raise DatasetError(f"{header_path}: field `{key}` must be a non-empty list")
            widths.append(len(columns))
            pair = []
            for part in ("mean", "std"):
                values = self.header.get(norm, {}).get(part)
                if not isinstance(values, list) or len(values) != len(columns):
                    raise DatasetError(
                        f"{header_path}: field `{norm}.{part}` must list {len(columns)} values"
                    )
                array = np.asarray(values, dtype=np.float32)
                if not np.all(np.isfinite(array)) or (part == "std" and np.any(array <= 0)):
                    raise DatasetError(
                        f"{header_path}: field `{norm}.{part}` must be finite"
                        + (" and positive" if part == "std" else "")
                    )
                pair.append(array)
            norms.append(tuple(pair))
        self.widths = tuple(widths)
        rows = {"train": self.header.get("train_rows"), "validation": self.header.get("validation_rows")}
        self.splits = {}
        for split, names in FILES.items():
            matrices = []
            for name, width in zip(names, widths):
                file = os.path.join(path, name)
                try:
                    m = np.load(file, mmap_mode="r")
                except (OSError, ValueError) as e:
                    raise DatasetError(f"{file}: {e}") from e
                if m.dtype != np.float32 or m.ndim != 2:
                    raise DatasetError(f"{file}: expected a 2-D float32 matrix, found {m.dtype} {m.shape}")
                if m.shape != (rows[split], width):
                    raise DatasetError(
                        f"{file}: shape {m.shape}, the header needs ({rows[split]}, {width})"
                    )
                matrices.append(m)
            self.splits[split] = Split(matrices, norms)

    @property
    def train(self):
        return self.splits["train"]

    @property
    def validation(self):
        return self.splits["validation"]
