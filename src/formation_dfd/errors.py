"""Domain exceptions. Each subclasses the built-in that fits, so callers may catch either.

The command line prints any of them as one line, ``formation-dfd <command>: error: <message>``,
and exits with its ``exit_status``.
"""

from __future__ import annotations


class FormationDFDError(Exception):
    """Base class of every error this package raises on purpose."""

    exit_status: int = 2  # the command line's status: bad input, nothing was done


class ScenarioError(FormationDFDError, ValueError):
    """A scenario file or a scenario override is invalid; the message names the key."""


class GraphError(FormationDFDError, ValueError):
    """A sensing graph is invalid (cycle, self-link, orphan follower, unknown vehicle)."""


class ModelError(FormationDFDError, ValueError):
    """A model handed to the detection tools is unusable (e.g. non-minimum phase)."""


class DesignError(FormationDFDError, ValueError):
    """A design problem is ill-posed, infeasible, or its solution failed a certificate; or a
    design file is not one."""


class CommandFailed(FormationDFDError, RuntimeError):
    """The input was accepted but the work could not be finished (a run failed, or its folder
    could not be written); nothing was left behind."""

    exit_status = 1
