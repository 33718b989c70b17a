"""Physical parameters: one declaration per parameter, one meaning in every engine.

A ``factor`` parameter's value is a factor of the engine's own nominal (1.0 = as
shipped): applying it writes ``nominal * factor`` into the engine field and reads it
back. A ``value`` parameter (the N-chain's hidden values) is written as given.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

#: Factors outside this range are refused: they are not a shift of the physics but a different task.
FACTOR_RANGE = (1e-2, 10.0)


@dataclass(frozen=True)
class Parameter:
    """One physical parameter of a domain.

    ``read`` and ``write`` take the unwrapped environment and move absolute engine
    values (a scalar or a vector, e.g. one friction coefficient per link). ``nominal``
    reads the value to restore before each draw; when ``None`` the wrapper keeps the
    value it read before it first wrote anything.
    """

    name: str
    scales: str
    field: str
    read: Callable[[Any], np.ndarray]
    write: Callable[[Any, np.ndarray], None]
    kind: Literal["factor", "value"] = "factor"
    nominal: Callable[[Any], np.ndarray] | None = None
    check: Callable[[str, Any, Any], np.ndarray] | None = None


def check_factor(name: str, value: Any) -> float:
    """A factor must be a finite number inside :data:`FACTOR_RANGE`."""
    lo, hi = FACTOR_RANGE
    outside = ValueError(
        f"factor for {name!r} must be a finite positive number in [{lo}, {hi}] "
        f"(a multiple of the engine's nominal, 1.0 = as shipped); got {_short(value)}"
    )
    try:
        factor = float(value)
    except OverflowError:  # an integer beyond any float, e.g. 10**400
        raise outside from None
    except (TypeError, ValueError):
        raise ValueError(f"factor for {name!r} must be a number; got {_short(value)}") from None
    if isinstance(value, bool) or not math.isfinite(factor) or not lo <= factor <= hi:
        raise outside
    return factor


def _short(value: Any) -> str:
    """``repr(value)``, cut to 60 characters (an integer of 400 digits is named, not printed whole)."""
    try:
        text = repr(value)
    except ValueError:  # an integer past Python's 4300-digit conversion limit
        return f"an integer of more than {sys.get_int_max_str_digits()} digits"
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"


def validate_params(
    domain_id: str, parameters: Sequence[Parameter], params: Mapping[str, Any] | None, env: Any = None
) -> dict[str, Any]:
    """Check names and values of user-given parameters; return them normalised (floats, arrays).

    ``env`` (the unwrapped environment, when there is one) lets a value parameter check
    its shape against the task, e.g. one hidden value per N-chain state.
    """
    if params is None:
        return {}
    if not isinstance(params, Mapping):
        raise ValueError(f"params for {domain_id!r} must be a mapping of parameter name to value; got {params!r}")
    by_name = {p.name: p for p in parameters}
    out: dict[str, Any] = {}
    for name, value in params.items():
        if name not in by_name:
            raise ValueError(f"unknown parameter {name!r} for domain {domain_id!r}; known: {', '.join(by_name)}")
        p = by_name[name]
        if p.kind == "factor":
            out[name] = check_factor(name, value)
        else:
            assert p.check is not None, f"value parameter {name!r} declares no check"
            out[name] = p.check(name, value, env)
    return out


def as_json_value(value: np.ndarray | float) -> float | list[float]:
    """A scalar as a float, anything longer as a list of floats."""
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else [float(x) for x in arr.ravel()]
