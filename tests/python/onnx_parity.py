"""Checks an ONNX model Ringside exported against Ringside's own predictor.

Usage: onnx_parity.py FOLDER [THREADS]

FOLDER holds model.onnx and the rows Ringside wrote beside it: x.npy and g.npy (raw
inputs), y.npy and alpha.npy (its predictor's outputs for them). Runs the full ONNX checker,
then ONNX Runtime on the CPU at batch 1 (every row) and batch 64, and prints one JSON object:
the largest difference from Ringside's outputs relative to the largest output, per output and
batch size, and the batch-1 latency. THREADS (default 1) sets ONNX Runtime's intra-op threads.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort


def relative(got, want):
    """Largest |got - want| over the largest |want|."""
    scale = float(np.max(np.abs(want)))
    return float(np.max(np.abs(got - want))) / (scale if scale > 0 else 1.0)


def main():
    folder = Path(sys.argv[1])
    threads = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    model_path = folder / "model.onnx"
    onnx.checker.check_model(str(model_path), full_check=True)
    model = onnx.load(str(model_path))
    x, g = np.load(folder / "x.npy"), np.load(folder / "g.npy")
    y, alpha = np.load(folder / "y.npy"), np.load(folder / "alpha.npy")

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    session = ort.InferenceSession(
        str(model_path), options, providers=["CPUExecutionProvider"]
    )

    def run(batch):
        ys, alphas, seconds = [], [], []
        for at in range(0, len(x), batch):
            feed = {"x": x[at : at + batch], "g": g[at : at + batch]}
            start = time.perf_counter()
            out_y, out_alpha = session.run(["y", "alpha"], feed)
            seconds.append(time.perf_counter() - start)
            ys.append(out_y)
            alphas.append(out_alpha)
        return np.concatenate(ys), np.concatenate(alphas), np.array(seconds)

    report = {
        "onnx": onnx.__version__,
        "onnxruntime": ort.__version__,
        "opset": [o.version for o in model.opset_import],
        "operators": sorted({n.op_type for n in model.graph.node}),
        "checker": "passed",
        "rows": int(len(x)),
        "threads": threads,
    }
    run(1)  # warm-up
    for batch in (1, 64):
        got_y, got_alpha, seconds = run(batch)
        report[f"batch_{batch}"] = {
            "y_relative": relative(got_y, y),
            "alpha_relative": relative(got_alpha, alpha),
            "median_us": float(np.median(seconds) * 1e6),
            "p99_us": float(np.percentile(seconds, 99) * 1e6),
        }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
