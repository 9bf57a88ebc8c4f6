"""`python -m ringside_torch train DATASET --out MODEL`: trains Ringside's MANN with PyTorch
on a Ringside dataset folder and writes a Ringside model file. Run it under
`torchrun --nproc-per-node N` for N processes (one per GPU; gloo on CPUs). `--like TRACE`
takes the settings, starting weights and row orders of `ringside train --trace TRACE`."""

import argparse
import json
import os
import sys

import numpy as np
import torch

from ringside_torch import train as training
from ringside_torch.dataset import FILES, DatasetError
from ringside_torch.model_file import ModelFileError


def parser():
    p = argparse.ArgumentParser(prog="ringside_torch", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train a MANN on a Ringside dataset folder")
    t.add_argument("dataset", help="dataset folder (`ringside dataset` makes it)")
    t.add_argument("--out", required=True, help="model file to write (Ringside's format)")
    t.add_argument("--like", metavar="TRACE", help="a `ringside train --trace` folder: its settings, start weights and row orders")
    t.add_argument("--epochs", type=int, help="epochs (default: the thesis preset's 150, or the trace's)")
    t.add_argument("--batch-size", type=int)
    t.add_argument("--learning-rate", type=float)
    t.add_argument("--experts", type=int)
    t.add_argument("--hidden", type=int)
    t.add_argument("--gating-hidden", type=int)
    t.add_argument("--keep-probability", type=float, help="dropout's keep probability (1: off)")
    t.add_argument("--seed", type=int, help="initialization and shuffling seed")
    t.add_argument("--max-steps", type=int, help="stop after this many batches")
    t.add_argument("--losses-out", help="write every batch's loss here (.npy, 1 x steps, float64)")
    t.add_argument("--device", help="cpu, cuda or cuda:N (default: the GPU when there is one)")
    t.add_argument("--threads", type=int, help="CPU threads per process (torch.set_num_threads)")
    return p


def settings(args):
    """The training settings, the start weights' file and the row orders the arguments ask for."""
    config, start, orders = {}, None, None
    if args.like:
        with open(os.path.join(args.like, "config.json"), encoding="utf-8") as f:
            config = json.load(f)["training"]
        start = os.path.join(args.like, "start.safetensors")
        orders = np.load(os.path.join(args.like, "order.npy"))
    for key in ("epochs", "batch_size", "experts", "hidden", "gating_hidden", "keep_probability", "seed"):
        value = getattr(args, key)
        if value is not None:
            if args.like and key != "epochs":
                raise SystemExit(f"--{key.replace('_', '-')}: the trace {args.like} fixes it")
            config[key] = value
    if args.learning_rate is not None:
        config.setdefault("optimizer", {})["learning_rate"] = args.learning_rate
    for key, low in (("epochs", 1), ("batch_size", 1), ("experts", 1), ("hidden", 1), ("gating_hidden", 1)):
        if key in config and config[key] < low:
            raise SystemExit(f"--{key.replace('_', '-')} must be at least {low}, got {config[key]}")
    if "keep_probability" in config and not 0.0 < config["keep_probability"] <= 1.0:
        raise SystemExit(f"--keep-probability must be in (0, 1], got {config['keep_probability']}")
    return config, start, orders


def main(argv=None):
    args = parser().parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    config, start, orders = settings(args)
    # Checked before the run, not after hours of it.
    folder = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
        print(f"error: --out {args.out}: the folder {folder} does not exist or is not writable", file=sys.stderr)
        return 1
    inputs = [os.path.join(args.dataset, f) for f in ("header.json", *FILES["train"], *FILES["validation"])]
    if any(os.path.exists(f) and os.path.samefile(f, args.out) for f in inputs if os.path.exists(args.out)):
        print(f"error: --out {args.out} is a file of the dataset it reads; choose another file", file=sys.stderr)
        return 1
    try:
        losses = training.train(
            args.dataset, args.out, config, start=start, orders=orders, max_steps=args.max_steps, device=args.device
        )
    except (DatasetError, ModelFileError, ValueError, FloatingPointError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    rank = int(os.environ.get("RANK", "0"))
    if args.losses_out and rank == 0:
        np.save(args.losses_out, np.asarray(losses, dtype=np.float64).reshape(1, -1))
    if rank == 0:
        print(f"wrote {args.out} ({len(losses)} steps)")
    return 0
