"""Errors a user can cause: each carries one clear message and ends the CLI with exit status 2."""

from __future__ import annotations

import tomllib
from collections.abc import Iterable
from pathlib import Path


class UserError(Exception):
    """A mistake in a file or argument the user supplied (tree, mission, plume, link address).

    The message names the file, the key or node, and what was expected.
    """

    exit_status = 2


def did_you_mean(word: str, choices: Iterable[str], cutoff: float = 0.7) -> str:
    """`` (did you mean X?)`` when one of ``choices`` is close to ``word`` (a typo; difflib's
    similarity at least ``cutoff``), else ""."""
    import difflib

    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=cutoff)
    return f" (did you mean {close[0]}?)" if close else ""


def where(path: object, key: str | None = None) -> str:
    """Format a location for an error message: ``file`` or ``file: key``."""
    return f"{path}: {key}" if key else f"{path}"


def read_toml(path: Path, what: str) -> dict:
    """The tables of a user's TOML file; UserError naming the file when it is missing, a folder,
    unreadable, not UTF-8 text or not TOML. ``what`` names the kind of file ("mission", "world")."""
    if path.is_dir():
        raise UserError(f"{path}: is a folder, expected a {what} .toml file")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: {what} file not found") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text (UTF-8) TOML file") from None
    except OSError as err:
        raise UserError(f"{path}: cannot read it: {err.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise UserError(f"{path}: not valid TOML ({err})") from None


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so the mission ends the way Ctrl-C ends it: the
    vehicle is told to stop safely, the log flushed and the summary written."""


class ControlYielded(Exception):
    """The vehicle's pilot (or the vehicle itself) took control away from the backseat: a mode
    change or disarm the backseat did not command. The run ends; nothing is re-commanded."""
