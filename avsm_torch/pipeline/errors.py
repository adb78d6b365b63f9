"""Errors the pipeline raises, with one-line messages that name the option at fault.

The ``avsm`` command prints the message and exits 1 for :class:`PipelineError`, 2 for
:class:`UsageError`.
"""
from __future__ import annotations

from typing import Mapping

__all__ = ["PipelineError", "UsageError", "Terminated", "one_line", "reword"]


class PipelineError(Exception):
    """A runtime failure with a message for the user: a missing or unreadable input, audio that
    fits neither format, a model that cannot run on the input (``avsm`` exit code 1)."""


class UsageError(PipelineError):
    """A bad option value found before any work, e.g. an unknown model (``avsm`` exit code 2)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM during a run, raised like Ctrl-C so that every clean-up runs (``avsm`` exit code 143)."""


def one_line(text: object) -> str:
    """``text`` with every run of whitespace, newlines included, as one space."""
    return " ".join(str(text).split())


def reword(e: Exception, names: Mapping[str, str]) -> str:
    """An io-layer message ``"start: ..."`` with its argument renamed to the option (``--start: ...``)."""
    msg = one_line(str(e))
    for arg, opt in names.items():
        if msg.startswith(arg + ":"):
            return opt + ":" + msg[len(arg) + 1 :]
    return msg
