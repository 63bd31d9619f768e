"""Exception types of drillscope.

Every error that bad input can cause is a :class:`DrillscopeError`. Its message is one
plain sentence that names the file, the place in it and the fix; the command line prints
that sentence and exits with code 2. The classes also subclass the matching built-in
exception, as python-control does, so library users can catch ``ValueError``.
"""

from __future__ import annotations

__all__ = ["DrillscopeError", "ParameterError", "ScenarioError", "FormatError"]


class DrillscopeError(Exception):
    """Base class of every error caused by bad input."""


class ParameterError(DrillscopeError, ValueError):
    """A drill-string or friction parameter is missing, unknown or impossible."""


class ScenarioError(DrillscopeError, ValueError):
    """A simulation scenario is malformed or impossible."""


class FormatError(DrillscopeError, ValueError):
    """A log file cannot be read or written in the requested format."""
