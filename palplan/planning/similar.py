"""The job's similar transits: the motions from the pick to the pallet (and back) go round the same
obstacles, so the path searched for the first motion of each kind is tried, with its own ends,
for the others before OMPL is asked again. The first of each kind is planned before the others
(each group on both cores), so every result still depends only on the cell, not on the process
that planned it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

Kind = tuple[str, str]  # the kinds of a motion's two rest states: ("grasp", "release"), ...
T = TypeVar("T")


def leaders_and_followers(plans: Sequence[T], kind_of: Callable[[T], Kind]) -> tuple[list[T], list[T]]:
    """The first plan of each kind (planned first), and the others, each in their order."""
    seen: set[Kind] = set()
    leaders, followers = [], []
    for plan in plans:
        kind = kind_of(plan)
        (followers if kind in seen else leaders).append(plan)
        seen.add(kind)
    return leaders, followers


def examples_for(kind: Kind, searched: dict[Kind, np.ndarray]) -> list[np.ndarray]:
    """The interior vias (reduced space) of the leaders' searched transits worth trying for a
    motion of this kind: its own kind's, then the reverse kind's run backwards."""
    out = []
    for other, backwards in ((kind, False), ((kind[1], kind[0]), True)):
        path = searched.get(other)
        if path is not None and len(path) > 2:
            out.append(path[-2:0:-1] if backwards else path[1:-1])
    return out
