"""Adam with decoupled weight decay and cosine warm restarts (AdamWR), stepped per batch,
exactly as Ringside's optimizer: the schedule multiplies both the learning rate and the
weight decay; the decay is not multiplied by the learning rate (unlike `torch.optim.AdamW`);
with `normalized` decay (the original MANN code's) it is
`wd * sqrt(1 / (batches_per_epoch * period_epochs))`. Constants are rounded to float32 as
Ringside rounds them, so the same gradients give the same update to rounding."""

import math

import numpy as np
import torch


def schedule(step, batches_per_epoch, restart_epochs):
    """The cosine multiplier at `step` (batches since the start) and the current period in
    epochs: `0.5 (1 + cos(pi t / T))`, `t` batches into a period of `T` batches; periods
    last `restart_epochs`, then double."""
    period = max(restart_epochs, 1)
    start = 0
    per_epoch = max(batches_per_epoch, 1)
    while True:
        length = period * per_epoch
        if step < start + length:
            t = (step - start) / length
            return 0.5 * (1.0 + math.cos(math.pi * t)), period
        start += length
        period *= 2


class AdamWR:
    """The optimizer over `params` (Ringside's `AdamWConfig` fields as keywords)."""

    def __init__(
        self,
        params,
        batches_per_epoch,
        learning_rate=1e-3,
        weight_decay=2.5e-3,
        weight_decay_mode="normalized",
        restart_epochs=10,
        beta1=0.9,
        beta2=0.999,
        epsilon=1e-8,
    ):
        if weight_decay_mode not in ("plain", "normalized"):
            raise ValueError(f"weight_decay_mode `{weight_decay_mode}`: expected plain or normalized")
        self.params = list(params)
        self.batches_per_epoch = batches_per_epoch
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.normalized = weight_decay_mode == "normalized"
        self.restart_epochs = restart_epochs
        self.beta1, self.beta2, self.epsilon = beta1, beta2, epsilon
        self.step_count = 0
        self.m = [torch.zeros_like(p) for p in self.params]
        self.v = [torch.zeros_like(p) for p in self.params]

    def rates(self):
        """The learning rate and weight decay the next step uses."""
        multiplier, period = schedule(self.step_count, self.batches_per_epoch, self.restart_epochs)
        wd = self.weight_decay
        if self.normalized:
            wd *= math.sqrt(1.0 / (max(self.batches_per_epoch, 1) * period))
        return self.learning_rate * multiplier, wd * multiplier

    @torch.no_grad()
    def step(self):
        """One step from the parameters' `.grad`; returns the learning rate used."""
        lr, wd = self.rates()
        self.step_count += 1
        t = self.step_count
        f32 = np.float32
        b1, b2 = f32(self.beta1), f32(self.beta2)
        one_minus_b1, one_minus_b2 = float(f32(1.0) - b1), float(f32(1.0) - b2)
        step_size = float(f32(lr / (1.0 - self.beta1**t)))
        inv_bias2_sqrt = float(f32(1.0 / math.sqrt(1.0 - self.beta2**t)))
        eps, decay = float(f32(self.epsilon)), float(f32(wd))
        for p, m, v in zip(self.params, self.m, self.v):
            g = p.grad
            m.mul_(float(b1)).add_(g, alpha=one_minus_b1)
            v.mul_(float(b2)).addcmul_(g, g, value=one_minus_b2)
            update = (m * step_size) / (v.sqrt() * inv_bias2_sqrt + eps)
            p.sub_(update + decay * p)
        return lr
