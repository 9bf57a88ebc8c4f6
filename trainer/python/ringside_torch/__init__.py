"""Ringside's Mode-Adaptive Neural Network in PyTorch, for GPUs and clusters.

Trains the network `ringside train` trains (a gating network blending 8 expert networks,
MSE, AdamW with cosine warm restarts stepped per batch, the same initialization and
dropout) on a Ringside dataset folder, and writes a model file in Ringside's format that
`ringside evaluate`, `serve`, `export` and the workstation open unchanged.

Data flow: `dataset.DatasetFolder` memory-maps the folder's `.npy` files and normalizes each
batch as it is gathered -> `mann.Mann` forward -> MSE -> backward -> `optim.AdamWR` step;
under `torchrun` every process takes its share of each global batch and
`DistributedDataParallel` sums the gradients (`train.train`). `model_file` reads and writes
Ringside's safetensors model files; `cli` is `python -m ringside_torch train`.
"""

__all__ = ["cli", "dataset", "mann", "model_file", "optim", "train"]
