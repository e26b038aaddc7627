"""The one exception type that the CLI turns into a one-line message and exit code 2."""


class UsageError(ValueError):
    """Bad input from a person: a flag out of range, an unknown name, a broken file."""
