"""The Mode-Adaptive Neural Network as Ringside lays it out: a gating network (3 dense
layers, ELU, softmax over K experts) whose output blends K expert networks (3 layers, ELU
after the first two). Each expert layer is one product against all K experts stacked side
by side (`W` is inputs x K*outputs, `B` is K x outputs), then a per-sample weighted sum:
for a linear layer, blending outputs is blending weights. Tensor names and shapes are the
model file's."""

import math

import torch
import torch.nn.functional as F
from torch import nn

# The model file's tensor names, in Ringside's parameter order.
NAMES = (
    "gating.0.weight",
    "gating.0.bias",
    "gating.1.weight",
    "gating.1.bias",
    "gating.2.weight",
    "gating.2.bias",
    "experts.0.weight",
    "experts.0.bias",
    "experts.1.weight",
    "experts.1.bias",
    "experts.2.weight",
    "experts.2.bias",
)


def shapes(x, g, y, hidden, gating_hidden, experts):
    """The twelve parameter shapes, in `NAMES` order."""
    k = experts
    return (
        (g, gating_hidden),
        (1, gating_hidden),
        (gating_hidden, gating_hidden),
        (1, gating_hidden),
        (gating_hidden, k),
        (1, k),
        (x, k * hidden),
        (k, hidden),
        (hidden, k * hidden),
        (k, hidden),
        (hidden, k * y),
        (k, y),
    )


class Mann(nn.Module):
    """The network; `keep` is dropout's keep probability (1: off), applied as Ringside does to
    the input of every layer, the raw inputs included."""

    def __init__(self, dims, keep=1.0):
        super().__init__()
        self.dims = dict(dims)
        self.keep = keep
        d = self.dims
        for name, shape in zip(NAMES, shapes(d["x"], d["g"], d["y"], d["hidden"], d["gating_hidden"], d["experts"])):
            self.register_parameter(_attr(name), nn.Parameter(torch.zeros(shape)))

    def tensor(self, name):
        """The parameter stored under the model file's `name`."""
        return getattr(self, _attr(name))

    def ordered(self):
        """The parameters in `NAMES` order."""
        return [self.tensor(n) for n in NAMES]

    @torch.no_grad()
    def init_(self, generator=None):
        """Ringside's (the original MANN code's) initialization: expert weights uniform in
        +-sqrt(6 / (fan_in * fan_out)), gating weights in +-sqrt(6 / (fan_in + fan_out)),
        zero biases."""
        k = self.dims["experts"]
        for i, p in enumerate(self.ordered()):
            if i % 2 == 1:
                p.zero_()
                continue
            rows, cols = p.shape
            expert = i >= 6
            fan_out = cols // k if expert else cols
            bound = math.sqrt(6.0 / (rows * fan_out if expert else rows + fan_out))
            p.uniform_(-bound, bound, generator=generator)

    def _drop(self, v):
        if self.keep >= 1.0 or not self.training:
            return v
        return F.dropout(v, p=1.0 - self.keep, training=True)

    def forward(self, x, g):
        """The normalized output and the gating weights `alpha` (batch x K) of a batch."""
        v0, c0, v1, c1, v2, c2, w0, b0, w1, b1, w2, b2 = self.ordered()
        h = self._drop(g)
        h = self._drop(F.elu(h @ v0 + c0))
        h = self._drop(F.elu(h @ v1 + c1))
        alpha = torch.softmax(h @ v2 + c2, dim=1)
        h = self._drop(x)
        h = self._drop(F.elu(_blend(h @ w0, b0, alpha)))
        h = self._drop(F.elu(_blend(h @ w1, b1, alpha)))
        return _blend(h @ w2, b2, alpha), alpha


def _blend(stacked, bias, alpha):
    """`out[b, o] = sum_k alpha[b, k] (stacked[b, k*O + o] + bias[k, o])`."""
    k, o = bias.shape
    per_expert = stacked.view(stacked.shape[0], k, o) + bias
    return torch.bmm(alpha.unsqueeze(1), per_expert).squeeze(1)


def _attr(name):
    return name.replace(".", "_")
