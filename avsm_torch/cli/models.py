"""``avsm models``: the zoo's models with a one-line description each."""
from __future__ import annotations

import argparse

__all__ = ["add_parser", "run", "describe"]


def describe(name: str) -> str:
    """The ``description`` of model ``name`` from its YAML configuration ("" when absent)."""
    from ..models import get_config

    return str(get_config(name).get("description", "")).strip()


def add_parser(subparsers: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Register ``avsm models``."""
    p = subparsers.add_parser(
        "models",
        help="list the models of the zoo",
        description="List the zoo's model names (for --model and avsm_torch.create_model) with a description.",
    )
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``avsm models``; returns the exit code."""
    from ..models import list_models

    names = list_models()
    width = max((len(n) for n in names), default=0)
    for n in names:
        print(f"{n:<{width}}  {describe(n) or '(no description in its configuration)'}")
    return 0
