"""Errors a person can act on.

Anything raised as a :class:`UserError` reaches the terminal as one line and exit code 2, never as a
traceback: it means the input (a file, a flag, a checkpoint) is wrong, and the message says how.
"""


class UserError(Exception):
    """Bad input: the message names what is wrong and what was expected."""

    exit_code = 2


class ConfigError(UserError):
    """A config or mission file that is missing, malformed, or holds a wrong key or value."""


class NotBuiltError(UserError):
    """A subcommand that is planned but not built yet."""


class StoppedByUser(UserError):
    """Ctrl-C or SIGTERM: the message says what was kept and how to go on."""

    exit_code = 130
