"""casshell's version (one place: ``casshell.__version__`` is this one)."""
__version__ = "0.2.0"
