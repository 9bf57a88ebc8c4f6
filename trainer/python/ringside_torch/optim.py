"""Adam with decoupled weight decay and cosine warm restarts (AdamWR), stepped per batch,
as Ringside's optimizer: the schedule multiplies both the learning rate and the weight
decay, and a weight shrinks by the scheduled decay itself (not by the learning rate times
it); with `normalized` decay (the original MANN code's) the decay is
`wd * sqrt(1 / (batches_per_epoch * period_epochs))`."""

import math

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
    """The optimizer over `params` (Ringside's `AdamWConfig` fields as keywords).

    It is `torch.optim.AdamW` (fused where this build has it) with the learning rate and
    the weight decay set before every step: AdamW shrinks a weight by `lr * weight_decay`,
    so the decay Ringside applies, `wd * multiplier`, is `weight_decay = wd / learning_rate`
    at the scheduled `lr = learning_rate * multiplier`; the Adam part is the same formula
    (`lr / (1 - beta1^t) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)`)."""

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
        if not learning_rate > 0:
            raise ValueError(f"learning_rate must be positive, got {learning_rate}")
        self.batches_per_epoch = batches_per_epoch
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.normalized = weight_decay_mode == "normalized"
        self.restart_epochs = restart_epochs
        self.step_count = 0
        params = list(params)
        options = {"lr": learning_rate, "betas": (beta1, beta2), "eps": epsilon, "weight_decay": 0.0}
        try:
            self.inner = torch.optim.AdamW(params, fused=True, **options)
        except (RuntimeError, TypeError, ValueError):
            self.inner = torch.optim.AdamW(params, foreach=True, **options)

    def rates(self):
        """The learning rate and weight decay the next step uses."""
        multiplier, period = schedule(self.step_count, self.batches_per_epoch, self.restart_epochs)
        wd = self.weight_decay
        if self.normalized:
            wd *= math.sqrt(1.0 / (max(self.batches_per_epoch, 1) * period))
        return self.learning_rate * multiplier, wd * multiplier

    def step(self):
        """One step from the parameters' `.grad`; returns the learning rate used."""
        lr, wd = self.rates()
        multiplier = lr / self.learning_rate
        for group in self.inner.param_groups:
            group["lr"] = lr
            # lr * weight_decay = wd: both carry the multiplier, so their ratio does not.
            group["weight_decay"] = wd / lr if multiplier > 0 else 0.0
        self.inner.step()
        self.step_count += 1
        return lr

    def zero_grad(self):
        self.inner.zero_grad(set_to_none=True)
