"""Errors a user can cause: each carries one clear message and ends the CLI with exit status 2."""

from __future__ import annotations


class UserError(Exception):
    """A mistake in a file or argument the user supplied (tree, mission, plume, link address).

    The message names the file, the key or node, and what was expected.
    """

    exit_status = 2


def where(path: object, key: str | None = None) -> str:
    """Format a location for an error message: ``file`` or ``file: key``."""
    return f"{path}: {key}" if key else f"{path}"
