"""The project's error hierarchy, shared by every package (``sim`` and ``experiments`` import it from here).

Messages say what was wrong, what was expected and what was received, and list the options where there are some.
Errors caused by bad input also inherit :class:`ValueError`, so callers that only know the built-ins still catch them.
"""

from __future__ import annotations


class CoopsimError(Exception):
    """Base class of every error coopsim raises on purpose."""


class ConfigError(CoopsimError, ValueError):
    """A configuration value, argument or file content is invalid (wrong value, unknown key or name)."""


class ShapeError(ConfigError):
    """An array has the wrong shape."""


class DesignError(CoopsimError):
    """The gain design cannot proceed, e.g. its starting gain does not stabilise the team."""


class SimulationError(CoopsimError, RuntimeError):
    """A simulation stopped abnormally (NaN, MuJoCo warning, joint limit, tracking bound)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the signal arrives (:func:`raise_on_sigterm`): it stops a run as Ctrl-C does — the loop
    ends as ``interrupted`` and keeps its record — and the command exits with 128 + 15 = 143."""

    EXIT_STATUS = 143


SIGTERM_MESSAGE, CTRL_C_MESSAGE = "interrupted (SIGTERM)", "interrupted (Ctrl-C)"
"""The stop messages of a run stopped by SIGTERM or Ctrl-C (:func:`describe_interrupt`)."""


def describe_interrupt(exc: BaseException) -> str:
    """:data:`SIGTERM_MESSAGE` for :class:`Terminated`, else :data:`CTRL_C_MESSAGE`."""
    return SIGTERM_MESSAGE if isinstance(exc, Terminated) else CTRL_C_MESSAGE


def interrupt_exit_status(exc: BaseException) -> int:
    """The exit status of a command stopped by ``exc``: 143 for SIGTERM, 130 for Ctrl-C."""
    return Terminated.EXIT_STATUS if isinstance(exc, Terminated) else 130


def raise_on_sigterm() -> None:
    """From now on SIGTERM raises :class:`Terminated` in the main thread (a command's entry point calls it, so that
    ``kill`` keeps a run's data as Ctrl-C does). Nothing happens outside the main thread."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def handle(signum, frame) -> None:
        raise Terminated()

    signal.signal(signal.SIGTERM, handle)
