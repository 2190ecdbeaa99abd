"""Errors keep their cause: an exception raised by a progress callback or a signal handler
comes back as itself, and no raw built-in escapes from campaign and result files or from
sizes beyond 64 bits (each is a BearingError naming the file or the field)."""

from __future__ import annotations

import signal

import pytest

import bearingrs as br


class Custom(Exception):
    pass


class CustomBase(BaseException):
    pass


RAISED = [
    ValueError("from the callback"),
    ZeroDivisionError("division"),
    Custom("custom"),
    CustomBase("a BaseException of the user's"),
    br.InvalidInput("field: the user's own"),
    SystemExit(3),
    KeyboardInterrupt(),
]

SCENARIOS = {
    # one thread: the callback is called from inside the time loop
    "seed_example": lambda: br.scenarios.seed_example(),
    # 1 054 followers: the time loop runs on the pool and this thread watches it
    "lattice": lambda: br.scenarios.planar_lattice(33, 32),
}


@pytest.mark.parametrize("name", list(SCENARIOS))
@pytest.mark.parametrize("exc", RAISED, ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("after", [1, 3])
def test_a_callback_exception_propagates_as_itself(name, exc, after):
    sc = SCENARIOS[name]()
    calls = []

    def progress(step, total):
        calls.append((step, total))
        if len(calls) == after:
            raise exc

    # far longer than the test may take: it ends only through the callback
    with pytest.raises(BaseException) as info:
        sc.simulate(1e5, 1e-4, 10**7, progress=progress)
    assert info.value is exc
    assert type(info.value) is type(exc)  # not SimulationInterrupted, not wrapped
    assert len(calls) == after
    step, total = calls[-1]
    assert 0 < step < total
    note = f"at step {step} of {total}"
    assert any(note in n for n in getattr(info.value, "__notes__", []))


def test_sys_exit_in_a_callback_is_not_swallowed():
    sc = br.scenarios.seed_example()

    def progress(step, total):
        raise SystemExit(7)

    with pytest.raises(SystemExit) as info:
        sc.simulate(1e5, 1e-4, 10**7, progress=progress)
    assert info.value.code == 7


def test_a_signal_handler_exception_propagates_as_itself():
    sc = br.scenarios.seed_example()

    def on_alarm(signum, frame):
        raise TimeoutError("the user's deadline")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        with pytest.raises(TimeoutError, match="the user's deadline"):
            sc.simulate(1e5, 1e-4, 10**7, progress=False)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_a_callback_that_returns_normally_changes_nothing():
    sc = br.scenarios.seed_example()
    seen = []
    res = sc.simulate(2.0, 1e-4, 100, progress=lambda s, t: seen.append((s, t)))
    plain = sc.simulate(2.0, 1e-4, 100, progress=False)
    assert (res.q == plain.q).all()
    assert seen and seen[-1][0] == seen[-1][1] == 20000
