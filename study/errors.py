"""Errors a user can cause. The CLI prints them as one line and exits with status 2; anything
else is a bug and keeps its traceback."""
from contracts.errors import ConfigError


class UserError(Exception):
    """Bad input from a user (a missing model, a finished participant, a bad form entry)."""


USER_ERRORS = (UserError, ConfigError, FileExistsError)
