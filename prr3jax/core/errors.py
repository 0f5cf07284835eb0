"""The base of every error that a user's input causes."""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """A user error (bad input, a motion out of the workspace, an unwritable output); the message
    says what and where. The commands print it and exit with status 2."""
