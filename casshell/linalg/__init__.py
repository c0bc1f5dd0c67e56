"""casshell.linalg."""
