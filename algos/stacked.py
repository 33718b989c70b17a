"""K networks of one shape as one set of tensors with a leading member axis (the population's networks).

Weights are ``[M, in, out]``, biases ``[M, 1, out]``; a forward is one ``torch.baddbmm`` per layer,
the arithmetic of :func:`algos.policy.forward` (so an exported member evaluates to the same bits).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch as th
from torch import nn

from algos import policy


class UnsupportedModel(ValueError):
    """A model whose settings the population trainer does not implement (use the per-job SB3 trainer)."""


def linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class StackedMLP(nn.Module):
    """``M`` MLPs of one shape: ``x [M, B, in] -> [M, B, out]`` with one ``baddbmm`` per layer."""

    def __init__(self, nets: Sequence[Sequence[nn.Linear]], activation: type[nn.Module]) -> None:
        super().__init__()
        depth = len(nets[0])
        if any(len(n) != depth for n in nets):
            raise UnsupportedModel("the members' networks differ in depth")
        self.weights = nn.ParameterList(
            nn.Parameter(th.stack([n[i].weight.detach().T.contiguous() for n in nets])) for i in range(depth)
        )
        self.biases = nn.ParameterList(
            nn.Parameter(th.stack([n[i].bias.detach().unsqueeze(0) for n in nets])) for i in range(depth)
        )
        self.activation = activation()
        self.autocast: str | None = None  # a device type: the hidden layers run in bfloat16 under autocast

    def forward(self, x: th.Tensor) -> th.Tensor:
        last = len(self.weights) - 1
        if self.autocast is not None and last > 0:
            with th.autocast(self.autocast, dtype=th.bfloat16):
                for w, b in zip(self.weights[:last], self.biases[:last], strict=True):
                    x = self.activation(th.baddbmm(b, x, w))
            x = x.float()
            return th.baddbmm(self.biases[last], x, self.weights[last])
        return policy.forward(x, list(self.weights), list(self.biases), self.activation)

    def write(self, index: int, layers: Sequence[nn.Linear]) -> None:
        """Copy network ``index`` of the stack into ``layers`` (an SB3 module's Linear layers)."""
        with th.no_grad():
            for w, b, layer in zip(self.weights, self.biases, layers, strict=True):
                layer.weight.copy_(w[index].T)
                layer.bias.copy_(b[index, 0])


def polyak(params: Sequence[th.Tensor], targets: Sequence[th.Tensor], tau: float) -> None:
    with th.no_grad():  # as SB3's polyak_update, on the stacked tensors
        for param, target in zip(params, targets, strict=True):
            target.data.mul_(1 - tau)
            th.add(target.data, param.data, alpha=tau, out=target.data)
