"""Plain data that crosses stage boundaries: rest states, motion paths, timed trajectories."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from palplan.collision.world import Scene


@dataclass(frozen=True)
class RestState:
    """Where the robot stops: home, a grasp or a release."""

    kind: str  # "home" | "grasp" | "release"
    box: int | None
    q: np.ndarray
    tool_pose: np.ndarray


@dataclass(frozen=True)
class Portion:
    """A stretch of a motion path [first, last] (waypoint indices) with one kind and one scene."""

    kind: str  # "retreat" | "transit" | "approach"
    first: int
    last: int
    scene: Scene


@dataclass(frozen=True)
class MotionPath:
    """A geometric path between two rest states: retreat, transit, approach."""

    label: str
    start: RestState
    end: RestState
    held: int | None  # box carried along the whole motion
    waypoints: np.ndarray  # (N, 6)
    portions: tuple[Portion, ...]
    plan_stats: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Event:
    kind: str  # "grasp" | "release"
    time: float
    box: int
    box_pose: np.ndarray  # 4x4 world pose of the box centre


@dataclass(frozen=True)
class Segment:
    kind: str  # "retreat" | "transit" | "approach" | "dwell"
    start: float
    end: float
    box: int  # held box, -1 when none
    motion: int  # index of the motion (or of the dwell's rest state)
    scene: Scene


@dataclass(frozen=True)
class Trajectory:
    """Samples on a uniform clock, plus what happens when."""

    times: np.ndarray  # (N,)
    positions: np.ndarray  # (N, 6) rad
    velocities: np.ndarray  # (N, 6) rad/s
    accelerations: np.ndarray  # (N, 6) rad/s^2
    box: np.ndarray  # (N,) int, held box index or -1
    events: tuple[Event, ...]
    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def period(self) -> float:
        return float(self.times[1] - self.times[0])
