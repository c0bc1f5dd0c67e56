"""casshell.discrete."""
