"""The one engine driver (``mechanopore.engine``) and its observers: observers are called at
exactly the steps they ask for, in order; chunk boundaries never change a trajectory; an
observer can end a run; the interrupt flag stops it between chunks after the step's observers;
a blow-up says the run's own step."""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
import pytest

from mechanopore.config import parse_config
from mechanopore.engine import (
    CHECKPOINT_KEYS,
    REF_KEYS,
    BlowUp,
    Driver,
    SimulationError,
    interrupt_flag,
    make_engine,
    next_multiple,
    state_of,
)
from mechanopore.observers import Checkpoint, Thermo
from mechanopore.simulation import initial_state


def _engine(step: int = 0, **model: object):
    cfg = parse_config(
        {"channel": {"kind": "periodic", "length": 12.0, "height": 10.0}, "run": {"seed": 4}}
    )
    m = dict(cfg.engine_model(4), **model)
    return make_engine(m, initial_state(cfg, 4), step=step)


class Recorder:
    def __init__(self, every: int, log: list, name: str, stop_at: int | None = None):
        self.every, self.log, self.name, self.stop_at = every, log, name, stop_at

    def next_step(self, step: int) -> int | None:
        return next_multiple(step, self.every)

    def observe(self, driver: Driver) -> bool:
        self.log.append((self.name, driver.step, driver.engine.step))
        return self.stop_at is not None and driver.step >= self.stop_at


def test_observers_are_called_at_their_steps_in_order():
    log: list = []
    d = Driver(_engine(step=50), step=0, offset=50)
    status = d.run(30, [Recorder(10, log, "a"), Recorder(15, log, "b")])
    assert status == "complete" and d.step == 30 and d.engine.step == 80
    assert log == [
        ("a", 10, 60),
        ("b", 15, 65),
        ("a", 20, 70),
        ("a", 30, 80),
        ("b", 30, 80),
    ]


def test_chunks_do_not_change_the_trajectory():
    a, b = Driver(_engine()), Driver(_engine())
    a.run(40, [])
    b.run(40, [Recorder(3, [], "x"), Recorder(7, [], "y")])  # 17 stops instead of 1
    sa, sb = state_of(a.engine), state_of(b.engine)
    for k in ("x", "y", "vx", "vy", "spin"):
        assert np.array_equal(sa[k], sb[k]), k


def test_an_observer_ends_the_run():
    log: list = []
    d = Driver(_engine())
    assert d.run(None, [Recorder(5, log, "a", stop_at=20), Recorder(4, log, "b")]) == "stopped"
    assert d.step == 20
    # the other observers of the step still see it, in their order
    assert log[-2:] == [("a", 20, 20), ("b", 20, 20)]


def test_the_interrupt_flag_stops_after_the_observers_of_the_step():
    log: list = []
    flag = threading.Event()

    class Interrupting(Recorder):
        def observe(self, driver):
            super().observe(driver)
            if driver.step == 12:
                flag.set()

    d = Driver(_engine())
    status = d.run(100, [Interrupting(4, log, "a"), Recorder(6, log, "b")], flag)
    assert status == "interrupted" and d.step == 12
    assert log[-2:] == [("a", 12, 12), ("b", 12, 12)]  # every observer of step 12 ran


def test_sigint_and_sigterm_set_the_flag_and_the_handlers_come_back():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    for signum in (signal.SIGINT, signal.SIGTERM):
        with interrupt_flag(second="ignore") as flag:
            os.kill(os.getpid(), signum)
            os.kill(os.getpid(), signum)  # a second one is ignored
            assert flag.is_set()
        with interrupt_flag() as flag, pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
            assert flag.is_set()
            os.kill(os.getpid(), signum)  # the hard stop of an interactive run
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_a_blow_up_counts_the_runs_own_steps():
    e = _engine(step=1000, dt=5.0)  # far too large a step: it blows up within a few
    d = Driver(e, step=0, offset=1000)
    with pytest.raises(BlowUp) as info:
        d.run(500, [])
    err = info.value
    assert isinstance(err, SimulationError)
    assert err.engine_step == err.step + 1000 and 0 < err.step <= 500
    assert f"blow-up at step {err.step}, particle {err.particle}" in str(err)


def test_a_driver_refuses_an_engine_at_another_step():
    with pytest.raises(SimulationError, match="engine is at step 7"):
        Driver(_engine(step=7), step=0, offset=0)


def test_thermo_rows_at_every_and_at_the_end():
    e = _engine()
    th = Thermo(every=4, end=10, dt=0.01, area=120.0, crossings=lambda eng: 0)
    saves: list[int] = []
    d = Driver(e)

    def save():
        saves.append(d.step)

    d.run(10, [th, Checkpoint(save, every=5)])
    assert [int(r[0]) for r in th.rows] == [4, 8, 10]
    assert saves == [5, 10]
    assert th.csv().splitlines()[0].startswith("step,time,kin_x")


def test_checkpoint_between_list_rebuilds_resumes_bitwise():
    """A checkpoint taken between two neighbour-list rebuilds (positions moved since the
    reference positions) resumes bitwise through ``make_engine``; without the references the
    engine still starts (it rebuilds its list from the positions)."""
    a = _engine(sort_every=1000)
    a.run(61)
    snap = a.snapshot()
    assert not np.array_equal(snap["x"], snap["x_ref"]), "step 61 is between two rebuilds"
    cfg = parse_config(
        {"channel": {"kind": "periodic", "length": 12.0, "height": 10.0}, "run": {"seed": 4}}
    )
    m = dict(cfg.engine_model(4), sort_every=1000)
    state = {k: snap[k] for k in CHECKPOINT_KEYS}
    b = make_engine(m, state, step=a.step, forces=True)
    a.run(80)
    b.run(80)
    sa, sb = a.snapshot(), b.snapshot()
    for k in CHECKPOINT_KEYS:
        assert np.array_equal(sa[k], sb[k]), k
    bare = {k: v for k, v in state.items() if k not in REF_KEYS}
    c = make_engine(m, bare, step=61, forces=True)
    c.run(5)
