"""casshell.app."""
