"""User-facing errors: the CLI prints their one-line message and exits with status 2."""


class PssimError(Exception):
    """Base of every error caused by user input (files, options, configs)."""
