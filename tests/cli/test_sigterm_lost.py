"""A SIGTERM whose exception is lost on the way still ends the command with 143.

Python runs a signal handler at whatever bytecode the main thread is on. When that is a ``__del__``,
a finalizer, or a Python function that C code calls and then clears its error, the handler's
``Terminated`` is swallowed; numba's dispatcher, boxing a kernel's results, turns it into a
``SystemError`` instead (seen in CI: a run given SIGTERM half a second into its bar ran to its end
and exited 0). Each case is made here on purpose, in the process, with a real SIGTERM."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from evservo.cli import main
from evservo.cli.safety import EXIT_TERMINATED, Terminated, raise_if_terminated, terminate_cleanly, was_terminated

pytestmark = pytest.mark.timeout(60)


def sigterm_swallowed() -> None:
    """Send SIGTERM to this process and lose the handler's exception, as an unraisable ``__del__`` does."""
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler runs here, at once
        raise AssertionError("the SIGTERM handler did not run")
    except Terminated:
        pass


def sigterm_wrapped() -> None:
    """Send SIGTERM and raise the handler's exception wrapped, as numba's dispatcher does."""
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
        raise AssertionError("the SIGTERM handler did not run")
    except Terminated as exc:
        raise SystemError("CPUDispatcher(<function kernel>) returned a result with an exception set") from exc


def test_a_lost_sigterm_is_raised_again_at_the_next_step_and_when_the_block_ends():
    steps = []
    with pytest.raises(Terminated), terminate_cleanly():
        sigterm_swallowed()
        for step in range(3):
            steps.append(step)
            raise_if_terminated()
    assert steps == [0]
    with pytest.raises(Terminated), terminate_cleanly():
        sigterm_swallowed()  # no step checks: the end of the block does
    with terminate_cleanly():  # a new block starts clean: an old SIGTERM does not end it
        raise_if_terminated()


def test_a_wrapped_sigterm_is_found_in_the_exception_chain_and_a_plain_fault_is_not():
    with pytest.raises(Terminated), terminate_cleanly():  # the block's end raises it again
        with pytest.raises(SystemError) as wrapped:
            sigterm_wrapped()
        assert was_terminated(wrapped.value)
    with terminate_cleanly():
        assert not was_terminated(SystemError("a fault of its own"))
        assert not was_terminated(ValueError("bad input"))


@pytest.mark.parametrize("lose", [sigterm_swallowed, sigterm_wrapped], ids=["swallowed", "wrapped"])
def test_the_command_line_exits_143_when_a_command_lost_its_sigterm(monkeypatch, capsys, lose):
    def command(args):
        lose()
        return 0  # reached only when the command went on as if nothing came

    monkeypatch.setattr(sys.modules["evservo.cli.main"], "cmd_run", command)
    assert main(["run", "sudden-start"]) == EXIT_TERMINATED
    err = capsys.readouterr().err
    assert "evservo run: terminated (SIGTERM); no output was left half-written" in err
    assert "Traceback" not in err and "SystemError" not in err


def test_a_fault_of_a_command_is_not_taken_for_a_sigterm(monkeypatch):
    def command(args):
        raise SystemError("a fault of its own")

    monkeypatch.setattr(sys.modules["evservo.cli.main"], "cmd_run", command)
    with pytest.raises(SystemError, match="a fault of its own"):
        main(["run", "sudden-start"])
