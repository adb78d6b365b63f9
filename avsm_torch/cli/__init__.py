"""The ``avsm`` command line: ``avsm run``, ``avsm image``, ``avsm demo``, ``avsm eval``, ``avsm models``.

Each subcommand lives in its own module of this package, which exposes
``add_parser(subparsers)`` (registers the subcommand and sets ``func``) and ``run(args) -> int``.
:func:`main` parses, dispatches and turns errors into messages and exit codes.

Exit codes: 0 success, 1 runtime error (missing or unreadable input, failure while running),
2 usage error (bad option, unknown model), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import List, Optional, Sequence

__all__ = ["main", "build_parser", "SUBCOMMANDS"]

#: Modules of this package that define a subcommand, in the order ``--help`` lists them.
SUBCOMMANDS = ("run", "image", "demo", "eval", "models")


def build_parser() -> argparse.ArgumentParser:
    """The ``avsm`` argument parser with every subcommand registered."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="avsm",
        description=(
            "Proto-object audio-visual saliency (avsm_torch). Run 'avsm demo' for a first look, "
            "'avsm run VIDEO --audio FILE' on a 360-degree video with spatial audio, "
            "'avsm image PATH' on your own image, 'avsm models' for the zoo."
        ),
        epilog="Run 'avsm COMMAND --help' for the options of a command.",
    )
    parser.add_argument("--version", action="version", version=f"avsm_torch {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name in SUBCOMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    return parser


def _error(prog: str, message: str) -> None:
    print(f"{prog}: error: {message}", file=sys.stderr, flush=True)


def _interruption(e: BaseException) -> Optional[BaseException]:
    """The KeyboardInterrupt (or Terminated) in the cause/context chain of ``e``, if any."""
    seen = 0
    cur: Optional[BaseException] = e
    while cur is not None and seen < 32:
        if isinstance(cur, KeyboardInterrupt):
            return cur
        cur = cur.__cause__ if cur.__cause__ is not None else cur.__context__
        seen += 1
    return None


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``avsm``.

    Args:
        argv: the arguments without the program name (default ``sys.argv[1:]``).

    Returns:
        The exit code (0 success, 1 runtime error, 2 usage error, 130 interrupted, 143 terminated).
    """
    from ..pipeline.errors import Terminated
    from .common import CLIError, UsageError

    parser = build_parser()
    args_list: List[str] = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(args_list)
    except SystemExit as e:  # --help, --version, or a usage error argparse has printed
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if getattr(args, "func", None) is None:
        parser.print_usage(sys.stderr)
        _error("avsm", "a command is required: " + ", ".join(SUBCOMMANDS) + " (see 'avsm --help')")
        return 2
    prog = f"avsm {args.command}"
    from ..pipeline.allocator import tune_allocator

    tune_allocator()  # reuse freed temporaries instead of faulting in fresh pages every frame
    try:
        return int(args.func(args))
    except UsageError as e:
        _error(prog, str(e))
        return 2
    except CLIError as e:
        _error(prog, str(e))
        return 1
    except Terminated:
        _error(prog, "terminated (SIGTERM); the output folder holds what it held before")
        return 143
    except KeyboardInterrupt:
        _error(prog, "interrupted; the output folder holds what it held before")
        return 130
    except SystemError as e:
        # a signal handler's exception raised inside a C extension's callback into Python (numba
        # loading a kernel from its cache) comes back wrapped: the interruption is its cause
        cause = _interruption(e)
        if isinstance(cause, Terminated):
            _error(prog, "terminated (SIGTERM); the output folder holds what it held before")
            return 143
        if cause is not None:
            _error(prog, "interrupted; the output folder holds what it held before")
            return 130
        _error(prog, f"{type(e).__name__}: {e}")
        return 1
    except (OSError, ValueError, TypeError, RuntimeError) as e:
        _error(prog, f"{type(e).__name__}: {e}")
        return 1
