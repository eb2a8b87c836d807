"""Plain data that crosses stage boundaries: rest states, motion paths, timed trajectories."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from palplan.collision.world import Scene
from palplan.production.timeline import Timeline


@dataclass(frozen=True)
class RestState:
    """Where the robot stops: home, a grasp or a release."""

    kind: str  # "home" | "grasp" | "release"
    box: int | None
    q: np.ndarray
    tool_pose: np.ndarray


@dataclass(frozen=True)
class VerticalLine:
    """A straight vertical line above a rest pose, bottom (the rest pose) first."""

    heights: np.ndarray  # (N,) m above the rest pose, 0 first
    points: np.ndarray  # (N, 6) configurations at those heights

    @property
    def length(self) -> float:
        return float(self.heights[-1])


@dataclass(frozen=True)
class MotionPath:
    """A geometric path between two rest states: retreat line, transit vias, approach line."""

    label: str
    start: RestState
    end: RestState
    held: int | None  # box carried along the whole motion
    retreat: VerticalLine | None  # up from the start (none from home)
    transit: np.ndarray  # (K, 4) vias in the sub-space's free joints, from the retreat's top to the approach's
    approach: VerticalLine | None  # up from the end, run downwards (none to home)
    scenes: dict[str, Scene]  # "retreat" | "transit" | "approach" -> what is where, and allowed touches
    plan_stats: dict = field(default_factory=dict)
    reuses: int | None = None  # index of an earlier motion with the same path (same slots, same scene)
    # the lines continued up by each of timing.line_extensions_m ("retreat" | "approach" -> extra
    # -> line, None where out of reach), for the timing to try; not collision-checked yet
    longer_lines: dict[str, dict[float, VerticalLine | None]] = field(default_factory=dict)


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
    timeline: Timeline | None = None  # a production shift's, when the trajectory is one (times as here)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def period(self) -> float:
        return float(self.times[1] - self.times[0])
