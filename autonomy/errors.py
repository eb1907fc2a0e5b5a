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


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so the mission ends the way Ctrl-C ends it: the
    vehicle is told to stop safely, the log flushed and the summary written."""


class ControlYielded(Exception):
    """The vehicle's pilot (or the vehicle itself) took control away from the backseat: a mode
    change or disarm the backseat did not command. The run ends; nothing is re-commanded."""
