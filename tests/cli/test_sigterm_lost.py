"""A SIGTERM or Ctrl-C whose exception is lost on the way still ends the command (143, 130).

Python runs a signal handler at whatever bytecode the main thread is on. When that is a ``__del__``,
a finalizer, or a Python function that C code calls and then clears its error, the handler's
exception is swallowed; numba's dispatcher, boxing a kernel's results, turns it into a
``SystemError`` instead (seen in CI: a run given SIGTERM half a second into its bar ran to its end
and exited 0). Each case is made here on purpose, in the process, with a real signal."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from evservo.cli import main
from evservo.cli.safety import (
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    Terminated,
    raise_if_stopped,
    stop_handled,
    stopped_by,
    terminate_cleanly,
)

pytestmark = pytest.mark.timeout(60)

STOPS = {signal.SIGTERM: Terminated, signal.SIGINT: KeyboardInterrupt}


@pytest.fixture(autouse=True)
def ctrl_c_as_from_a_terminal():
    """Python's own Ctrl-C handler, as a terminal's shell gives it (one without job control starts
    background jobs, such as CI's, with SIGINT ignored, and the block leaves an ignored Ctrl-C alone)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_an_ignored_ctrl_c_stays_ignored_inside_the_block():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with terminate_cleanly():
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        os.kill(os.getpid(), signal.SIGINT)
        raise_if_stopped()
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def swallowed(signum: int) -> None:
    """Send ``signum`` to this process and lose the handler's exception, as an unraisable ``__del__`` does."""
    try:
        os.kill(os.getpid(), signum)
        time.sleep(5)  # the handler runs here, at once
        raise AssertionError("the signal's handler did not run")
    except STOPS[signum]:
        pass


def wrapped(signum: int) -> None:
    """Send ``signum`` and raise the handler's exception wrapped, as numba's dispatcher does."""
    try:
        os.kill(os.getpid(), signum)
        time.sleep(5)
        raise AssertionError("the signal's handler did not run")
    except STOPS[signum] as exc:
        raise SystemError("CPUDispatcher(<function kernel>) returned a result with an exception set") from exc


def run_command(monkeypatch, command) -> None:
    """Make ``evservo run`` call ``command(args)`` instead of a simulation."""
    monkeypatch.setattr(sys.modules["evservo.cli.main"], "cmd_run", command)


@pytest.mark.parametrize("signum", STOPS, ids=["SIGTERM", "SIGINT"])
def test_a_lost_stop_is_raised_again_at_the_next_step_and_when_the_block_ends(signum):
    steps = []
    with pytest.raises(STOPS[signum]), terminate_cleanly():
        swallowed(signum)
        for step in range(3):
            steps.append(step)
            raise_if_stopped()
    assert steps == [0]
    with pytest.raises(STOPS[signum]), terminate_cleanly():
        swallowed(signum)  # no step checks: the end of the block does
    raise_if_stopped()  # outside a block nothing is pending
    with terminate_cleanly():  # a new block starts clean
        raise_if_stopped()


def test_a_wrapped_stop_is_found_in_the_exception_chain_and_a_plain_fault_is_not():
    with terminate_cleanly():
        assert stopped_by(SystemError("a fault of its own")) is None
        assert stopped_by(ValueError("bad input")) is None
    with pytest.raises(Terminated), terminate_cleanly():  # the block's end raises it again
        with pytest.raises(SystemError) as caught:
            wrapped(signal.SIGTERM)
        assert isinstance(stopped_by(caught.value), Terminated)


@pytest.mark.parametrize("lose", [swallowed, wrapped])
@pytest.mark.parametrize(
    ("signum", "code", "why"),
    [(signal.SIGTERM, EXIT_TERMINATED, "terminated (SIGTERM)"), (signal.SIGINT, EXIT_INTERRUPTED, "interrupted")],
    ids=["SIGTERM", "SIGINT"],
)
def test_the_command_line_ends_with_the_stops_code_when_a_command_lost_it(monkeypatch, capsys, lose, signum, code, why):
    def command(args):
        lose(signum)
        return 0  # reached only when the command went on as if nothing came

    run_command(monkeypatch, command)
    assert main(["run", "sudden-start"]) == code
    err = capsys.readouterr().err
    assert f"evservo run: {why}" in err and "no output was left half-written" in err
    assert "Traceback" not in err and "SystemError" not in err


def test_a_command_that_handles_ctrl_c_itself_keeps_its_own_ending(monkeypatch, capsys):
    def command(args):  # as evservo sweep does: keeps its finished runs, says how to resume
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            stop_handled()
            print("resume with the same command", file=sys.stderr)
            return 130
        return 0

    run_command(monkeypatch, command)
    assert main(["run", "sudden-start"]) == 130
    assert capsys.readouterr().err.strip() == "resume with the same command"


def test_a_fault_of_a_command_is_not_taken_for_a_stop(monkeypatch):
    def command(args):
        raise SystemError("a fault of its own")

    run_command(monkeypatch, command)
    with pytest.raises(SystemError, match="a fault of its own"):
        main(["run", "sudden-start"])


def test_a_stop_lost_inside_a_chunk_ends_evservo_replay_at_the_next_chunk(monkeypatch, capsys, tmp_path):
    """A replay of three chunks given a SIGTERM whose exception is lost in the first ends before the second
    (``evservo live`` is checked the same way in tests/io/test_live.py), with nothing written."""
    import numpy as np

    from evservo.events import DVS128, make_events
    from evservo.io import write_events
    from evservo.runs import replay as replay_module

    rng = np.random.default_rng(0)
    n = 250_000  # three chunks of the replay's 100,000 events
    t = np.sort(rng.integers(0, 500_000, n))
    path = write_events(tmp_path / "noise.npz", make_events(t, rng.integers(0, 128, n), rng.integers(0, 128, n),
                                                           rng.integers(0, 2, n), DVS128), DVS128)  # fmt: skip
    real_open, taken = replay_module._open, []

    def opened(p, *args):
        source = real_open(p, *args)
        inner = source.chunks

        def chunks():
            for events in inner():
                if not taken:
                    swallowed(signal.SIGTERM)
                taken.append(events.size)
                yield events

        return type(source)(source.path, source.format, source.sensor_size, source.n_events, chunks)

    monkeypatch.setattr(replay_module, "_open", opened)
    out = tmp_path / "replay"
    assert main(["replay", str(path), "--out", str(out), "--no-plots", "--no-progress"]) == EXIT_TERMINATED
    assert taken == [100_000]  # the check before handing the first chunk on ended it
    assert "evservo replay: terminated (SIGTERM)" in capsys.readouterr().err
    assert not out.exists()
