"""``python -m casshell``: the command line (:mod:`casshell.app.cli`)."""
import sys

from .app.cli import run

sys.exit(run())
