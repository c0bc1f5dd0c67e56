"""Command line: ``casshell reproduce``, ``solve``, ``trace``, ``equilibria``,
``stability``, ``solve3d``, ``critical-width``, ``folds``, ``sweep``, ``phase``, ``bench``,
``cache``, ``scenes`` (one module each in :mod:`casshell.app.commands`).

Every user mistake (unknown parameter, bad value, constriction, ...) prints one line
``casshell: error: ...`` and exits with status 2; ``--debug`` shows the traceback.
A solve that did not converge, or a computation that failed (a SolverError), exits with
status 1, and so does an output that cannot be written (a full disk or device); an interrupt (Ctrl-C) with 130, a
closed output pipe (``casshell ... | head``) quietly with 141.

The parser is built for the command being run: its module alone is imported and adds
its options (``casshell --help`` imports none), so that a command's start loads what
it uses and nothing else.
"""
from __future__ import annotations

import argparse
import errno
import importlib
import signal
import sys
import threading

from .._version import __version__
from ..errors import CasshellError, InputError, SolverError
from .commands import COMMANDS, module_name

__all__ = ["main", "build_parser", "DESCRIPTION"]

DESCRIPTION = ("Equilibrium shapes of thin axisymmetric morphoelastic shells (classical and "
               "large-bending theories): solve, trace, analyse, and reproduce the paper's "
               "results.")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *a, **kw):
        kw.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*a, **kw)

    def error(self, message):  # argparse's own usage errors: one line, status 2
        raise InputError(message)


def _command_in(argv: list[str]) -> str | None:
    """The command named in argv (the first argument that is not an option), if any."""
    names = {name for name, _ in COMMANDS}
    for arg in argv:
        if not arg.startswith("-"):
            return arg if arg in names else None
        if arg == "--":
            return None
    return None


def build_parser(command: str | None = None, *, full: bool = True) -> argparse.ArgumentParser:
    """The command line's parser.  Every command is listed with its help; the options
    of ``command`` alone are added (its module imported) when ``full`` is false, those
    of every command otherwise."""
    parser = _Parser(prog="casshell", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"casshell {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, help_text in COMMANDS:
        p = sub.add_parser(name, help=help_text)
        if full or name == command:
            module = importlib.import_module(module_name(name))
            module.arguments(p)
            p.set_defaults(func=module.run)
    return parser


def _one_line_warnings() -> None:
    """casshell's warnings on the command line: one line each, without source lines."""
    import warnings

    from ..errors import CasshellWarning

    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, CasshellWarning):
            print(f"casshell: warning: {message}", file=file or sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show


BROKEN_PIPE = 141  # the exit status of a process ended by SIGPIPE (128 + 13)
_FULL = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO}  # an output that cannot be written


def _tolerant_streams() -> None:
    """Characters the terminal's encoding lacks are escaped, not a UnicodeEncodeError."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.reconfigure(errors="backslashreplace")
        except (AttributeError, ValueError, OSError):
            pass


def _drop_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null, so that the flush at exit is
    quiet too."""
    import os

    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _terminated(signum, frame):
    """SIGTERM ends the command as an exit does (the exit handlers run: the temporary
    folders of compiled code are removed), with status 128 + 15."""
    raise SystemExit(128 + signum)


def run(argv: list[str] | None = None) -> int:
    """The ``casshell`` program (the console script and ``python -m casshell``): SIGTERM
    ends it as an exit does, then :func:`main`.  (``main`` itself, called from Python,
    leaves the caller's signal handlers alone.)"""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    return main(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    _tolerant_streams()
    _one_line_warnings()
    try:
        if argv[:1] == ["--version"]:
            print(f"casshell {__version__}")
            return 0
        args = build_parser(_command_in(argv), full=False).parse_args(argv)
        code = args.func(args)
        sys.stdout.flush()  # a reader that went away shows here, not at exit
        return code
    except SolverError as exc:  # the computation failed: not the user's input
        if debug:
            raise
        print(f"casshell: error: {exc}", file=sys.stderr)
        return 1
    except CasshellError as exc:
        if debug:
            raise
        print(f"casshell: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("casshell: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # casshell ... | head: the reader has all it wanted
        _drop_stdout()
        return BROKEN_PIPE
    except OSError as exc:
        if debug or exc.errno not in _FULL:
            raise
        _drop_stdout()  # (so that the flush at exit does not fail again)
        print(f"casshell: error: cannot write the output: {exc.strerror}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run())
