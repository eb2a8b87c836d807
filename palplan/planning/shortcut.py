"""Shortcuts of a planned polyline in the reduced space: every straight piece that replaces a
stretch of the path is checked whole before it is kept, so a shortcut never cuts across an
obstacle, and a path is only ever replaced by a cheaper one (PathCost: about the time the law
takes along it)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

SegmentFree = Callable[[np.ndarray], bool]  # whether the straight polyline through these points is free
PathCost = Callable[[np.ndarray], float]  # of a polyline: lower is better


def path_length(points: np.ndarray) -> float:
    """The polyline's length (2-norm of each piece, summed)."""
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def shortened(points: np.ndarray, segment_free: SegmentFree, roomy_free: SegmentFree, cost: PathCost, tries: int,
              via_samples: int, rng: np.random.Generator, smoothing_rounds: int = 0,
              smoothing_steps: tuple[float, ...] = ()) -> np.ndarray:
    """The polyline with its needless vertices dropped, then replaced by the cheapest path through
    one or two of `via_samples` points along it (free with room to spare, else free), then `tries`
    random shortcuts between two points along it (free with room), then its vertices pulled
    towards their neighbours (smoothed), and its vertices dropped again. Room lets the time law
    pass a via at speed, bowing off the polyline. Deterministic for a given rng."""
    path = without_needless_vertices(points, segment_free)
    path = fewest_vias(path, (roomy_free, segment_free), cost, via_samples)
    current = cost(path)
    for _ in range(tries):
        if len(path) < 3:
            break
        path, current = _random_shortcut(path, current, roomy_free, cost, rng)
    path = smoothed(path, (roomy_free, segment_free), cost, smoothing_rounds, smoothing_steps, current)
    return without_needless_vertices(path, segment_free)


def smoothed(path: np.ndarray, checks: tuple[SegmentFree, ...], cost: PathCost, rounds: int,
             steps: tuple[float, ...], current: float | None = None) -> np.ndarray:
    """Each inner vertex moved towards the nearest point of the straight line between its two
    neighbours, by the first of `steps` (fractions of the way) that makes the path cheaper and
    keeps its two pieces free by one of `checks` (room first); for up to `rounds` rounds, until
    a round moves none. A vertex a random sample of the search put off the way is pulled in.
    current: the path's cost, where the caller has it."""
    if rounds < 1 or len(path) < 3:
        return path
    if current is None:
        current = cost(path)
    for _ in range(rounds):
        moved = False
        for i in range(1, len(path) - 1):
            before, vertex, after = path[i - 1], path[i], path[i + 1]
            target = _nearest_on_segment(before, after, vertex)
            for step in steps:
                candidate = path.copy()
                candidate[i] = vertex + step * (target - vertex)
                candidate_cost = cost(candidate)
                if candidate_cost >= current:
                    continue
                if any(free(candidate[i - 1:i + 2]) for free in checks):
                    path, current, moved = candidate, candidate_cost, True
                    break
        if not moved:
            break
    return path


def _nearest_on_segment(a: np.ndarray, b: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The point of the straight piece from a to b nearest `point`."""
    piece = b - a
    share = float(np.dot(point - a, piece)) / max(float(np.dot(piece, piece)), np.finfo(float).tiny)
    return a + piece * min(max(share, 0.0), 1.0)


def without_needless_vertices(points: np.ndarray, segment_free: SegmentFree) -> np.ndarray:
    """From each kept vertex, straight on to the furthest vertex it sees freely (a straight piece
    is never longer, nor slower, than the pieces it replaces)."""
    kept = [0]
    last = len(points) - 1
    while kept[-1] < last:
        here = kept[-1]
        reach = here + 1  # the next vertex is always seen: the path's own piece, checked before
        for far in range(last, here + 1, -1):
            if segment_free(points[[here, far]]):
                reach = far
                break
        kept.append(reach)
    return points[kept]


def fewest_vias(path: np.ndarray, checks: tuple[SegmentFree, ...], cost: PathCost, samples: int) -> np.ndarray:
    """The cheapest path from the path's start to its end through one, else two, of `samples`
    points spread evenly along it (or its own vertices), if cheaper than the path and free by the
    first of `checks` that finds one. Candidates are checked cheapest first, so the first free one
    is taken; two-via candidates are checked at most `samples` times per check."""
    if len(path) < 3 or samples < 1:
        return path
    points = np.vstack([path[1:-1], along(path, np.arange(1, samples + 1) / (samples + 1))])
    start, end = path[0], path[-1]
    best = cost(path)
    order = np.argsort([_order(path, p) for p in points], kind="stable")  # two vias keep the path's order
    groups = (lambda: [np.array([start, p, end]) for p in points],
              lambda: [np.array([start, points[i], points[j], end])
                       for n, i in enumerate(order) for j in order[n + 1:]])
    for group, budget in zip(groups, (len(points), samples)):
        candidates = group()
        costs = np.array([cost(c) for c in candidates])
        ranked = [k for k in np.argsort(costs, kind="stable") if costs[k] < best][:budget]
        for free in checks:
            for k in ranked:
                if free(candidates[k]):
                    return candidates[k]
    return path


def along(path: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Points at these fractions of the polyline's length."""
    pieces = np.linalg.norm(np.diff(path, axis=0), axis=1)
    ends = np.concatenate([[0.0], np.cumsum(pieces)])
    at = np.asarray(fractions) * ends[-1]
    which = np.clip(np.searchsorted(ends, at, side="right") - 1, 0, len(pieces) - 1)
    share = (at - ends[which]) / np.where(pieces[which] > 0.0, pieces[which], 1.0)
    return path[which] + (path[which + 1] - path[which]) * share[:, None]


def _order(path: np.ndarray, point: np.ndarray) -> float:
    """Where along the path (its length, 0 to 1) the point lies nearest: two vias keep the path's order."""
    pieces = np.diff(path, axis=0)
    lengths = np.linalg.norm(pieces, axis=1)
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    along_piece = np.einsum("ij,ij->i", point - path[:-1], pieces)
    share = np.clip(along_piece / np.maximum(lengths ** 2, np.finfo(float).tiny), 0.0, 1.0)
    nearest = path[:-1] + pieces * share[:, None]
    k = int(np.argmin(np.linalg.norm(nearest - point, axis=1)))
    return float((ends[k] + share[k] * lengths[k]) / ends[-1])


def _random_shortcut(path: np.ndarray, current: float, segment_free: SegmentFree, cost: PathCost,
                     rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """One try: two points drawn along the path's length, joined straight if that is free and
    cheaper than `current` (the path's cost); the path and its cost after."""
    pieces = np.linalg.norm(np.diff(path, axis=0), axis=1)
    ends = np.concatenate([[0.0], np.cumsum(pieces)])
    a, b = np.sort(rng.uniform(0.0, ends[-1], 2))
    first, second = (int(np.clip(np.searchsorted(ends, s, side="right") - 1, 0, len(pieces) - 1)) for s in (a, b))
    if first == second:
        return path, current  # on one straight piece already
    at_a, at_b = along(path, np.array([a, b]) / ends[-1])
    candidate = np.vstack([path[:first + 1], at_a, at_b, path[second + 1:]])
    candidate_cost = cost(candidate)
    if candidate_cost >= current or not segment_free(np.array([at_a, at_b])):
        return path, current
    return candidate, candidate_cost
