"""Seeded field clutter: things of a disc's colour that are not discs (MBZIRC fields had them).

:func:`scatter` places tarps, jackets, straps, painted lines and round lids of the wrong size
(too big or too small to be a disc) in a rectangle, clear of given points (the discs, homes,
the drop zone), each in one of the discs' colours.  Sizes are those of the real things; a disc
is 0.2 m across.  Used by the simulator's field (``fleet sim world``, on by default) and by
the vision scenes.  Pure and seeded: the same rng state gives the same clutter.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.sim.world import CLUTTER_KINDS, COLORS, Clutter


def _size(kind: str, rng: np.random.Generator) -> tuple[float, float]:
    """(length_m, width_m) of one ``kind``."""
    if kind == "tarp":
        return float(rng.uniform(1.2, 2.5)), float(rng.uniform(0.8, 1.5))
    if kind == "jacket":
        return float(rng.uniform(0.55, 0.75)), float(rng.uniform(0.35, 0.5))
    if kind == "strap":
        return float(rng.uniform(0.6, 1.4)), float(rng.uniform(0.025, 0.05))
    if kind == "line":
        return float(rng.uniform(2.0, 6.0)), float(rng.uniform(0.05, 0.10))
    if kind == "lid":  # a bucket lid or a bottle cap: round, but not a disc's size
        d = float(rng.uniform(0.42, 0.6) if rng.random() < 0.6 else rng.uniform(0.04, 0.08))
        return d, d
    raise ValueError(f"unknown clutter kind {kind!r} (known: {', '.join(CLUTTER_KINDS)})")


def scatter(rng: np.random.Generator, bounds: tuple[float, float, float, float], count: int,
            avoid: list[tuple[float, float]] = (), clear_m: float = 1.0,
            kinds: tuple[str, ...] = CLUTTER_KINDS, colors: tuple[str, ...] = COLORS,
            tries: int = 200) -> list[Clutter]:
    """Up to ``count`` clutter items with centres in ``bounds`` (e0, n0, e1, n1) whose outline
    stays ``clear_m`` from every point of ``avoid``; fewer when the room runs out."""
    e0, n0, e1, n1 = bounds
    out: list[Clutter] = []
    for i in range(count):
        kind = kinds[i % len(kinds)]
        length, width = _size(kind, rng)
        reach = math.hypot(length, width) / 2
        for _ in range(tries):
            e, n = float(rng.uniform(e0, e1)), float(rng.uniform(n0, n1))
            if all(math.dist((e, n), a) > reach + clear_m for a in avoid):
                break
        else:
            continue
        out.append(Clutter(kind, colors[int(rng.integers(len(colors)))], round(e, 3),
                           round(n, 3), round(length, 3), round(width, 3),
                           round(float(rng.uniform(-math.pi, math.pi)), 3)))
    return out
