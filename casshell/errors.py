"""Errors raised by casshell.

Every error a user can provoke is a :class:`CasshellError`, so that callers (and the
command line) can catch one type and show one clear line instead of a traceback from
inside CasADi or IPOPT.
"""
from __future__ import annotations

__all__ = ["CasshellError", "InputError", "ConstrictionError", "SolverError", "CasshellWarning"]


class CasshellError(Exception):
    """Base class of every error casshell raises on purpose."""


class InputError(CasshellError, ValueError):
    """A parameter, mesh or option that casshell cannot accept (caught before solving)."""


class ConstrictionError(InputError):
    """A large-bending scene reaches the cell-constriction limit |eta| >= 1 (eq:eta)."""


class SolverError(CasshellError, RuntimeError):
    """The numerical solver did not converge (raised only when the caller asked to throw)."""


class CasshellWarning(UserWarning):
    """Something a user should know about a result that is still returned: a solve that
    did not converge, a result without an error bar, a model used outside its domain, a
    trace's mesh that no longer resolves the scene at the end."""
