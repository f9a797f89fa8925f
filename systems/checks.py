"""Checks of user input that name what they reject: the key, its value and
what is accepted (shared by the systems and the scenario)."""

from __future__ import annotations

import math

import numpy as np


class ScenarioError(ValueError):
    """A scenario value that is not accepted: which key, its value, what is accepted."""

    def __init__(self, key: str, value, accepted: str):
        self.key, self.value, self.accepted = key, value, accepted
        super().__init__(f"{key} = {format_value(value)}: {accepted}")


def format_value(value) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return repr(value) if isinstance(value, str) else str(value)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def number(key, value, *, low=None, low_open=True, unit="") -> float:
    """A finite number, optionally > low (or >= low); raises ScenarioError."""
    unit = f" ({unit})" if unit else ""
    if not _is_number(value):
        raise ScenarioError(key, value, f"must be a number{unit}")
    if not math.isfinite(value):
        raise ScenarioError(key, value, f"must be a finite number{unit}")
    if low is not None and not (value > low if low_open else value >= low):
        raise ScenarioError(
            key, value, f"must be a number {'>' if low_open else '>='} {low:g}{unit}"
        )
    return float(value)


def pair(key, value, *, low=None, low_open=True, unit="") -> tuple[float, float]:
    """Two finite numbers (optionally bounded below)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ScenarioError(key, value, f"must be two numbers [a, b]{f' ({unit})' if unit else ''}")
    for i, v in enumerate(value):
        if not _is_number(v) or not math.isfinite(v):
            raise ScenarioError(
                key, value, f"must be two finite numbers; item {i + 1} is {format_value(v)}"
            )
    out = tuple(float(v) for v in value)
    if low is not None and not all(v > low if low_open else v >= low for v in out):
        raise ScenarioError(key, value, f"must be two numbers {'>' if low_open else '>='} {low:g}")
    return out


def number_or_pair(key, value, **bounds):
    """A number or two numbers, as a 2-tuple."""
    if _is_number(value):
        v = number(key, value, **bounds)
        return (v, v)
    return pair(key, value, **bounds)
