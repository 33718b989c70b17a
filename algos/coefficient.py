"""One coefficient object for SAC's alpha and CLAC's beta: fixed, or tuned to a budget.

The regularised objective is ``E[sum r - coef * cost]``, where SAC's cost is ``log pi(a|s)``
(its budget is ``-target_entropy``) and CLAC's is the information ``I(s, a)`` (its budget is
the target capacity ``C``). The automatic form minimises ``-log(coef) * (cost - budget)``:
the coefficient grows while the measured cost exceeds the budget and shrinks below it.
"""

from __future__ import annotations

import math

import torch as th

from algos import losses


class Coefficient:
    """A fixed coefficient (``spec`` a float) or an automatic one (``"auto"`` / ``"auto_<init>"``).

    ``log_value`` is ``[members, 1, 1]``, which broadcasts against per-member costs ``[members, batch, 1]``:
    one agent's is a member of one, ``[1, 1, 1]``, and :meth:`stack` makes one of K members. :meth:`loss`
    returns one loss per member and :meth:`step` moves each member's coefficient by its own gradient
    (Adam is elementwise).
    """

    def __init__(self, spec: float | str, budget: float | None, lr: float, device: th.device | str = "cpu") -> None:
        self.spec = spec
        self.budget = budget
        if isinstance(spec, str):
            if not spec.startswith("auto"):
                raise ValueError(f"coefficient must be a number, 'auto' or 'auto_<initial value>'; got {spec!r}")
            init = float(spec.split("_", 1)[1]) if "_" in spec else 1.0
            if not (math.isfinite(init) and init > 0):
                raise ValueError(f"the initial value of an automatic coefficient must be positive; got {spec!r}")
            if budget is None:
                raise ValueError(f"coefficient {spec!r} is automatic and needs a target (capacity or entropy)")
            self.log_value = th.full((1, 1, 1), math.log(init), device=device, requires_grad=True)
            self.optimizer: th.optim.Adam | None = th.optim.Adam([self.log_value], lr=lr)
        else:
            value = float(spec)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"a fixed coefficient must be a finite number >= 0; got {spec!r}")
            self.log_value = th.full((1, 1, 1), math.log(value) if value > 0 else -math.inf, device=device)
            self.optimizer = None

    @classmethod
    def stack(cls, coefficients: list[Coefficient], device: th.device | str = "cpu") -> Coefficient:
        """The members of several coefficients (K agents' one each) as one (``log_value`` ``[K, 1, 1]``)."""
        first = coefficients[0]
        out = cls.__new__(cls)
        out.spec, out.budget = first.spec, first.budget
        out.log_value = th.cat([c.log_value.detach() for c in coefficients]).to(device)
        out.optimizer = None
        if first.automatic:
            assert first.optimizer is not None
            out.log_value.requires_grad_(True)
            out.optimizer = th.optim.Adam([out.log_value], lr=first.optimizer.param_groups[0]["lr"])
        return out

    @property
    def automatic(self) -> bool:
        return self.optimizer is not None

    @property
    def value(self) -> th.Tensor:
        """The coefficient, detached: what multiplies the cost in the target and the actor loss."""
        return th.exp(self.log_value.detach())

    def loss(self, cost: th.Tensor) -> th.Tensor | None:
        """``-log(coef) * (cost - budget)`` per member, the cost ``[members, batch, 1]``; ``None`` when fixed."""
        if self.optimizer is None:
            return None
        assert self.budget is not None
        return losses.coefficient_loss(self.log_value, cost, self.budget)

    def step(self, loss: th.Tensor) -> None:
        """One Adam step on the members' losses (their sum: each member gets exactly its own gradient)."""
        assert self.optimizer is not None
        self.optimizer.zero_grad()
        loss.sum().backward()
        self.optimizer.step()

    def scale(self, factor: float) -> None:
        """Multiply the coefficient by ``factor`` (MIRL's decay), fixed or automatic alike."""
        with th.no_grad():
            self.log_value += math.log(factor)
