"""Printed figures are cut, never rounded: a figure in a table or the README never claims more than
was measured (71.48 is 71.4, not 71.5)."""
from __future__ import annotations

import math


def cut(value: float, digits: int = 0) -> str:
    """``value`` cut (not rounded) to ``digits`` decimals; "–" for nan (not measured)."""
    if value != value:
        return "–"
    scale = 10 ** digits
    # The product's own rounding error must not cut a figure short: 0.29 * 100 is 28.999999999999996.
    return f"{math.floor(round(value * scale, 9)) / scale:.{digits}f}"


def signed_cut(value: float, digits: int = 0) -> str:
    """A gain or loss with its sign always shown, its digits cut toward zero: +2.0, -3.1 (-3.11)."""
    if value != value:
        return "–"
    return ("-" if value < 0 else "+") + cut(abs(value), digits)
