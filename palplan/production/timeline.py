"""What the scheduler returns: the shift's timeline, as plain data (times in s from the shift's start)."""

from __future__ import annotations

from dataclasses import dataclass

# the robot's spans: it moves, rests at a grasp or release, or waits at the ready pose
MOVE, DWELL, WAIT = "move", "dwell", "wait"
# the motions, each one of the cycle's table (inputs.CycleTimes)
READY_TO_GRASP, CARRY, RELEASE_TO_GRASP, RELEASE_TO_READY = "ready->grasp", "carry", "release->grasp", "release->ready"
# the trajectory's first and last motions, from home to the ready pose and back
HOME_TO_READY, READY_TO_HOME = "home->ready", "ready->home"
GRASP, RELEASE = "grasp", "release"
# why the robot waits
NO_BOX, EXCHANGE, SHEET = "no box", "station being exchanged", "slip sheet"
WAIT_CAUSES = (NO_BOX, EXCHANGE, SHEET)


@dataclass(frozen=True)
class RobotSpan:
    """One stretch of the robot's time. The spans follow each other without a gap.

    move: `what` is the motion; box is the box it goes to fetch (ready->grasp, release->grasp),
    carries (carry) or has just released (release->ready); station and slot are the slot the
    motion starts at (release->...) or ends at (carry).
    dwell: `what` is "grasp" or "release", of box `box` (at station and slot for a release).
    wait (at the ready pose, holding nothing): `what` is the cause; box is the box awaited (no
    box) or the last of the layer (slip sheet); station the station awaited or sheeted."""

    kind: str  # MOVE, DWELL or WAIT
    what: str
    start_s: float
    end_s: float
    box: int | None = None
    station: int | None = None
    slot: int | None = None

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class BoxRecord:
    """One box due at the belt within the shift."""

    index: int  # 0-based, in arrival order
    pallet: int  # 0-based over the shift: the pallet it is for
    station: int
    slot: int  # 0-based, in fill order
    due_s: float  # when it was due at the belt
    arrival_s: float | None  # when it joined the queue (later if the queue was full); None: not within the shift
    delay_s: float  # how long a full queue held it back: to its arrival, or to the infeed's end
    grasp_s: float | None  # None: never grasped in the shift
    release_s: float | None


@dataclass(frozen=True)
class SwapRecord:
    """A full pallet exchanged for an empty one at a station."""

    station: int
    pallet: int  # 0-based over the shift: the pallet taken away
    start_s: float
    end_s: float


@dataclass(frozen=True)
class QueueStep:
    """From time_s on, `boxes` boxes are on the belt (the one at the pick included)."""

    time_s: float
    boxes: int


@dataclass(frozen=True)
class Timeline:
    """The shift from 0 to span_s."""

    span_s: float
    infeed_end_s: float  # boxes due after this never arrive in the shift (shift_s, or span_s)
    spans: tuple[RobotSpan, ...]  # the robot's time, from 0 to span_s without a gap
    boxes: tuple[BoxRecord, ...]  # every box due by infeed_end_s
    swaps: tuple[SwapRecord, ...]
    queue: tuple[QueueStep, ...]  # from 0, each change of the queue's length
    queue_max: int
    boxes_per_pallet: int
    pallets_completed: int  # pallets whose last box is released

    @property
    def placed(self) -> tuple[BoxRecord, ...]:
        return tuple(b for b in self.boxes if b.release_s is not None)

    @property
    def arrived(self) -> tuple[BoxRecord, ...]:
        return tuple(b for b in self.boxes if b.arrival_s is not None)

    @property
    def left_on_belt(self) -> int:
        return len(self.arrived) - len(self.placed)
