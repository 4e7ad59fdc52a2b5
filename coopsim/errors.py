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
