"""Work shared with a forked child: every result, in order, whoever computed it."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from palplan.errors import CellError, PlanningError, UnreachableError
from palplan.parallel import SharedWork


@pytest.fixture(autouse=True)
def _both_cores(monkeypatch):
    """Work shared with a child, whatever PALPLAN_WORKERS the suite runs with (a test may set it)."""
    monkeypatch.delenv("PALPLAN_WORKERS", raising=False)


ITEM_S = 0.01  # one item's work: long enough that both processes take items on a loaded machine
CHILD_END_S = 5.0  # a child that sent its results has ended by then, even on a loaded machine


def test_results_come_back_in_item_order_from_both_processes():
    pids = SharedWork(lambda i: (time.sleep(ITEM_S) or i * i, os.getpid()), range(40)).results()
    assert [value for value, _ in pids] == [i * i for i in range(40)]
    assert os.getpid() in {pid for _, pid in pids}  # the parent did its share
    # the child ends on its own once its results are in (not waited for): none is left behind
    ends_by = time.monotonic() + CHILD_END_S
    while multiprocessing.active_children() and time.monotonic() < ends_by:
        time.sleep(_POLL_S)
    assert not multiprocessing.active_children()


def test_the_first_failing_item_raises_in_the_parent():
    def fn(i):
        if i in (7, 30):
            raise ValueError(f"item {i}")
        return i

    with pytest.raises(ValueError, match="item 7"):
        SharedWork(fn, range(40)).results()


def test_a_result_the_child_cannot_send_back_is_computed_again_here():
    parent = os.getpid()
    # a lambda cannot be pickled: whatever the child computed is lost and redone by the parent
    results = SharedWork(lambda i: (lambda: i) if os.getpid() != parent else i, range(10)).results()
    assert results == list(range(10))


class _NotRebuilt(Exception):
    """Pickles, but cannot be rebuilt from its pickle (its __init__ wants two arguments)."""

    def __init__(self, a, b):
        super().__init__(f"{a} {b}")


def test_a_result_the_parent_cannot_rebuild_is_computed_again_here():
    parent = os.getpid()

    def fn(i):
        if os.getpid() != parent:
            raise _NotRebuilt(i, "in the child")
        return i

    assert SharedWork(fn, range(10)).results() == list(range(10))


@pytest.mark.parametrize("error", [
    CellError("cell/x.toml", "pallet.stacks_xy_m", "a slot is 4.0 mm into cylinder_base"),
    UnreachableError("cell/x.toml", ["box 1 release: out of the arm's reach", "box 2 grasp: beyond A1"]),
    PlanningError("motion 3: no transit found"),
])
def test_palplan_errors_raised_in_the_child_come_back_whole(error):
    """The lines and transits are solved on both cores: an error in the child is raised here
    with the same type, message and fields."""
    import time

    parent, done_here = os.getpid(), []

    def fn(i):
        if os.getpid() == parent:
            done_here.append(i)
            time.sleep(0.2)  # the parent slow: the child takes the items after the first
        if i == 5:
            raise error
        return i

    with pytest.raises(type(error)) as raised:
        SharedWork(fn, range(8)).results()
    assert str(raised.value) == str(error)
    assert vars(raised.value) == vars(error)
    assert 5 not in done_here  # the child's own error, not the item done again here


def test_one_worker_when_asked(monkeypatch):
    monkeypatch.setenv("PALPLAN_WORKERS", "1")
    pids = SharedWork(lambda i: os.getpid(), range(10)).results()
    assert set(pids) == {os.getpid()}


@pytest.mark.parametrize("workers", ["1", "2"])
def test_each_item_says_when_it_was_done_on_one_clock(monkeypatch, workers):
    """finished_at: one time per item, between the start and the end of the work, whoever did it
    (the child's times are on the parent's clock); a slow item finishes after a quick one begun
    with it."""
    import time

    monkeypatch.setenv("PALPLAN_WORKERS", workers)
    began = time.perf_counter()
    work = SharedWork(lambda seconds: time.sleep(seconds) or seconds, [0.3, 0.0, 0.0, 0.0])
    assert work.results() == [0.3, 0.0, 0.0, 0.0]
    ended = time.perf_counter()
    assert len(work.finished_at) == 4
    assert all(began <= t <= ended for t in work.finished_at)
    assert work.finished_at[0] >= began + 0.3
    if workers == "2":
        assert work.shared and min(work.finished_at[1:]) < work.finished_at[0]  # done alongside the slow one


def test_the_child_holds_the_items_asked_until_the_parent_joins():
    """Items from hold_from on are begun by the child only once the parent is in results() (work
    nobody waits for yet leaves the core to the parent's own work); those before it are done
    meanwhile."""
    import time

    def fn(i):
        began = time.perf_counter()
        time.sleep(0.01)
        return os.getpid(), began

    work = SharedWork(fn, range(8), hold_from=4)
    time.sleep(0.5)  # the parent's own work
    joined = time.perf_counter()
    results = work.results()
    child = [(i, began) for i, (pid, began) in enumerate(results) if pid != os.getpid()]
    assert [i for i, _ in child if i < 4] == [0, 1, 2, 3]  # all done by the child meanwhile
    assert all(began < joined for i, began in child if i < 4)
    assert all(began >= joined for i, began in child if i >= 4)


def test_work_inside_a_child_is_done_there_alone():
    """A child (a daemon process) may not start one: work shared from inside it is done in it."""
    outer = os.getpid()

    def fn(i):
        if os.getpid() == outer:
            import time
            time.sleep(0.1)  # the child takes items meanwhile
        inner = SharedWork(lambda k: os.getpid(), range(4))
        return os.getpid(), inner.shared, set(inner.results())

    # by who took the item (the parent's own inner work may be done all by its own child, whose
    # pid is not the parent's either: the test once took that for the child's)
    results = SharedWork(fn, range(6)).results()
    in_child = [(pid, shared, pids) for pid, shared, pids in results if pid != outer]
    assert in_child, "the child took no item"
    assert all(not shared and pids == {pid} for pid, shared, pids in in_child)
    assert all(shared for pid, shared, _ in results if pid == outer)


CHILD_GONE_S = 0.3  # a child outlives its killed parent by at most this (measured: under 0.01 s on Linux)
CHILD_STOPS_S = 5.0  # without the kernel's signal, a child stops by its own polling within this
_POLL_S = 0.002  # how often the tests look whether a process is still there

_ORPHAN_SCRIPT = """
import os, sys, time
import palplan.parallel
from palplan.parallel import SharedWork

if sys.argv[2] == "polling":
    palplan.parallel._die_with_parent = lambda: None  # as on a system without prctl

def slow(item):
    time.sleep(0.2)
    return item

work = SharedWork(slow, list(range(100)), hold_from=int(sys.argv[1]))
print(work._process.pid, flush=True)
time.sleep(60)  # killed before it joins in
"""


@pytest.mark.parametrize("hold_from", [100, 3])
@pytest.mark.parametrize("ending, bound_s", [("kernel", CHILD_GONE_S), ("polling", CHILD_STOPS_S)])
def test_a_child_whose_parent_is_killed_stops_without_a_word(tmp_path, hold_from, ending, bound_s):
    """A parent killed outright (SIGKILL, the OOM killer: no exit handlers run) leaves its forked
    child at work it would do for no one, or waiting for the parent to join in. On Linux the
    kernel kills the child with its parent (prctl); elsewhere the child sees it is orphaned between
    pieces or while it waits, and stops. Either way it prints nothing (no broken-pipe traceback)."""
    script = tmp_path / "orphan.py"
    script.write_text(_ORPHAN_SCRIPT)
    parent = subprocess.Popen([sys.executable, str(script), str(hold_from), ending],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    time.sleep(0.5)
    assert running(child)  # at work, or waiting
    parent.kill()
    parent.wait()
    lived = outlived(child, bound_s)
    assert lived <= bound_s, f"the child {child} outlived its killed parent by {lived:.2f} s"
    assert parent.stderr.read() == ""  # the child's too: it shares the pipe


_INTERRUPTED_SCRIPT = """
import sys, time
from palplan.parallel import SharedWork

def slow(item):
    time.sleep(0.2)
    return item

work = SharedWork(slow, list(range(100)))
print(work._process.pid, flush=True)
try:
    work.results()
except KeyboardInterrupt:
    sys.exit(130)
"""


def test_ctrl_c_ends_the_child_at_once_and_quietly(tmp_path):
    """Ctrl-C reaches the whole process group: the child ends at once without a traceback, and the
    parent, interrupted while it joins in, stops the child's work rather than waiting for it."""
    script = tmp_path / "interrupted.py"
    script.write_text(_INTERRUPTED_SCRIPT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, start_new_session=True)
    child = int(parent.stdout.readline())
    time.sleep(0.5)
    os.killpg(parent.pid, signal.SIGINT)
    assert parent.wait(timeout=CHILD_STOPS_S) == 130
    assert outlived(child, CHILD_GONE_S) <= CHILD_GONE_S
    assert parent.stderr.read() == ""


def outlived(pid: int, bound_s: float) -> float:
    """Seconds until `pid` is gone, looked for up to twice the bound (then killed, and the time so far)."""
    began = time.monotonic()
    while running(pid) and time.monotonic() - began < 2 * bound_s:
        time.sleep(_POLL_S)
    lived = time.monotonic() - began
    if running(pid):
        os.kill(pid, signal.SIGKILL)
    return lived


def running(pid: int) -> bool:
    """Alive and not a zombie (an orphan that exited waits for whoever adopted it to reap it)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return False
    return fields[0] != "Z"


def children(pid: int) -> list[int]:
    """The live processes whose parent is `pid`."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(entry.name))
    return found
