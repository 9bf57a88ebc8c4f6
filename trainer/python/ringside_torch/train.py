"""The training loop: normalized rows in batches (each epoch's order from a Ringside trace,
or a seeded permutation), MSE, backward, one AdamWR step per batch, the validation loss
after every epoch, and a Ringside model file with its run record at the end.

Under `torchrun` every process takes its contiguous share of each global batch; each
scales its sum of squared errors by the global batch's size and the world size, so
`DistributedDataParallel`'s averaged gradient is exactly the gradient of the global batch's
mean loss, and every process steps the same weights. NCCL on GPUs, gloo on CPUs."""

import datetime
import json
import math
import os
import time

import numpy as np
import torch
import torch.distributed as dist

from ringside_torch import model_file
from ringside_torch.dataset import DatasetFolder
from ringside_torch.mann import NAMES, Mann
from ringside_torch.optim import AdamWR

# Ringside's `thesis` preset (`ringside train --preset thesis`), the fields of its TrainConfig.
THESIS = {
    "experts": 8,
    "hidden": 512,
    "gating_hidden": 32,
    "batch_size": 32,
    "epochs": 150,
    "keep_probability": 1.0,
    "optimizer": {
        "learning_rate": 1e-3,
        "weight_decay": 2.5e-3,
        "weight_decay_mode": "normalized",
        "restart_epochs": 10,
        "beta1": 0.9,
        "beta2": 0.999,
        "epsilon": 1e-8,
    },
    "seed": 1,
}


class World:
    """This process's place among the training processes (one, without `torchrun`)."""

    def __init__(self, device=None):
        self.size = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        local = int(os.environ.get("LOCAL_RANK", "0"))
        if device is None:
            device = f"cuda:{local}" if torch.cuda.is_available() else "cpu"
        self.device = torch.device(device)
        if self.device.type == "cuda":
            torch.cuda.set_device(self.device)
        if self.size > 1 and not dist.is_initialized():
            backend = "nccl" if self.device.type == "cuda" else "gloo"
            dist.init_process_group(backend, timeout=datetime.timedelta(minutes=10))

    def share(self, rows):
        """This process's contiguous part of a global batch's rows."""
        return np.array_split(rows, self.size)[self.rank]

    def sum(self, value):
        """`value` (a float) summed over the processes."""
        if self.size == 1:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return float(t.item())

    def close(self):
        if self.size > 1 and dist.is_initialized():
            dist.destroy_process_group()


def load_start(path, net):
    """Copies the weights of a model file (a trace's `start.safetensors`) into `net`."""
    header, tensors = model_file.read(path)
    theirs = {k: header["dims"][k] for k in ("x", "g", "y", "hidden", "gating_hidden", "experts")}
    if theirs != net.dims:
        raise model_file.ModelFileError(
            f"{path}: its network {theirs} does not fit this dataset and these settings {net.dims}"
        )
    with torch.no_grad():
        for name in NAMES:
            net.tensor(name).copy_(torch.from_numpy(tensors[name]))


@torch.no_grad()
def validation_loss(net, split, batch, device):
    """Mean loss over the split in batches of at least 256 rows (Ringside's measure)."""
    n = len(split)
    if n == 0:
        return None
    step = max(batch, 256)
    total = 0.0
    net.eval()
    for start in range(0, n, step):
        end = min(start + step, n)
        x, g, y = (torch.from_numpy(a).to(device) for a in split.gather(slice(start, end)))
        out, _ = net(x, g)
        total += float(torch.mean((out - y) ** 2)) * (end - start)
    net.train()
    return total / n


def train(dataset, out, config, start=None, orders=None, max_steps=None, device=None, log=print):
    """Trains on the dataset folder `dataset` with `config` (Ringside's TrainConfig fields;
    missing ones from the thesis preset) and writes the model file `out` (on the first
    process). `start`: a model file to start from instead of the seeded initialization;
    `orders`: epochs x rows, each epoch's row order. Returns the per-batch losses."""
    config = {**THESIS, **config, "optimizer": {**THESIS["optimizer"], **config.get("optimizer", {})}}
    world = World(device)
    started = time.time()
    data = DatasetFolder(dataset)
    n = len(data.train)
    if n == 0:
        raise ValueError(f"{dataset}: the dataset has no training rows")
    dx, dg, dy = data.widths
    dims = {
        "x": dx,
        "g": dg,
        "y": dy,
        "hidden": config["hidden"],
        "gating_hidden": config["gating_hidden"],
        "experts": config["experts"],
    }
    torch.manual_seed(config["seed"])
    net = Mann(dims, keep=config["keep_probability"])
    if start is not None:
        load_start(start, net)
    else:
        net.init_()
    net.to(world.device)
    model = net
    if world.size > 1:
        model = torch.nn.parallel.DistributedDataParallel(
            net, device_ids=[world.device.index] if world.device.type == "cuda" else None
        )
    batch = config["batch_size"]
    batches = math.ceil(n / batch)
    # Ringside's bf16 moments are a memory-traffic saving of its own kernels; here they are f32.
    opt_config = {k: v for k, v in config["optimizer"].items() if k != "moments"}
    optimizer = AdamWR(net.ordered(), batches, **opt_config)
    if orders is not None and (orders.ndim != 2 or orders.shape[1] != n):
        raise ValueError(f"the row orders have shape {orders.shape}, the dataset has {n} training rows")
    epochs = config["epochs"] if orders is None else min(config["epochs"], orders.shape[0])
    shuffle = torch.Generator().manual_seed(config["seed"])
    losses, history = [], []
    steps = samples = 0
    training_s = 0.0
    last = (None, None)
    for epoch in range(epochs):
        order = orders[epoch] if orders is not None else torch.randperm(n, generator=shuffle).numpy()
        total = 0.0
        epoch_start = time.perf_counter()
        for b in range(batches):
            rows = order[b * batch : (b + 1) * batch]
            x, g, y = (torch.from_numpy(a).to(world.device) for a in data.train.gather(world.share(rows)))
            output, _ = model(x, g)
            local = torch.sum((output - y) ** 2) / (len(rows) * dy)
            # DDP averages the processes' gradients; their sum is the global batch's.
            (local * world.size).backward()
            optimizer.step()
            optimizer.zero_grad()
            loss = world.sum(float(local.detach()))
            if not math.isfinite(loss):
                raise FloatingPointError(f"the loss became {loss} at epoch {epoch}, batch {b}")
            losses.append(loss)
            total += loss
            steps += 1
            samples += len(rows)
            if max_steps is not None and steps >= max_steps:
                break
        training_s += time.perf_counter() - epoch_start
        done = b + 1
        train_loss = total / batches if done == batches else total / done
        last = (train_loss, validation_loss(net, data.validation, batch, world.device))
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": train_loss,
                "validation_loss": last[1],
                "learning_rate": optimizer.rates()[0],
                "closed_loop": None,
            }
        )
        if world.rank == 0:
            v = "-" if last[1] is None else f"{last[1]:.5f}"
            log(f"epoch {epoch + 1:>3}: train {train_loss:.5f}, validation {v}, lr {optimizer.rates()[0]:.2e}")
        if max_steps is not None and steps >= max_steps:
            break
    if world.rank == 0:
        log(f"{steps} steps in {training_s:.1f} s: {samples / max(training_s, 1e-9):.0f} samples/s")
        save(out, net, data, config, history, last, world, time.time() - started)
    world.close()
    return losses


def save(out, net, data, config, history, last, world, wall_time_s):
    """The model file and its run record (`MODEL.run.json`), as `ringside train` writes them."""
    training = {
        **config,
        "trainer": f"ringside_torch (PyTorch {torch.__version__}, {world.size} process(es), {world.device.type})",
    }
    kept = {
        "epoch": len(history),
        "rule": "last epoch (PyTorch trainer)",
        "score": None,
        "losses": list(last),
    }
    header = {
        "format_version": model_file.MODEL_FORMAT_VERSION,
        "dims": net.dims,
        "dataset": data.header,
        "training": training,
        "final_train_loss": last[0],
        "final_validation_loss": last[1],
        "epochs": len(history),
        "history": history,
        "kept": kept,
        "wall_time_s": wall_time_s,
    }
    weights = {name: net.tensor(name).detach().cpu().numpy() for name in NAMES}
    model_file.write(out, header, weights)
    record = {
        "training": training,
        "sources": data.header.get("sources", []),
        "rows": [data.header["train_rows"], data.header["validation_rows"]],
        "epochs": len(history),
        "history": history,
        "kept": kept,
        "wall_time_s": wall_time_s,
    }
    root, _ = os.path.splitext(out)
    with open(root + ".run.json.tmp", "w", encoding="utf-8") as f:
        json.dump(record, f, indent=2)
    os.replace(root + ".run.json.tmp", root + ".run.json")
