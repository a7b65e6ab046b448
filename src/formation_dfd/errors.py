"""Domain exceptions. Each subclasses the built-in that fits, so callers may catch either."""

from __future__ import annotations


class FormationDFDError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(FormationDFDError, ValueError):
    """A scenario file or a scenario override is invalid; the message names the key."""


class GraphError(FormationDFDError, ValueError):
    """A sensing graph is invalid (cycle, self-link, orphan follower, unknown vehicle)."""


class ModelError(FormationDFDError, ValueError):
    """A model handed to the detection tools is unusable (e.g. non-minimum phase)."""
