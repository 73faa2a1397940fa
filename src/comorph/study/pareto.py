"""The Pareto front of a set of points, every objective minimised."""

from __future__ import annotations

import math
from collections.abc import Sequence


def dominates(a: Sequence[float], b: Sequence[float]) -> bool:
    """a is no worse than b in every objective and better in at least one."""
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


def pareto_front(points: Sequence[Sequence[float] | None]) -> list[bool]:
    """For each point, whether no other point dominates it. A point that is None or has a value that
    is not a finite number (a failed case, an objective not recorded) is never on the front and
    dominates nothing; points that are equal are all on the front (none is better than the other)."""
    usable = [p is not None and all(isinstance(v, int | float) and math.isfinite(v) for v in p) for p in points]
    candidates = [p for p, ok in zip(points, usable) if ok]
    return [ok and not any(dominates(other, p) for other in candidates) for p, ok in zip(points, usable)]
