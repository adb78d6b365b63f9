"""Shared test fixtures: where the project's shared reference data lives."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("AVSM_SHARED", REPO.parent / "shared"))


def shared_dir(*parts: str) -> Path:
    """Path below the shared reference folder; skips the test with a clear message if absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared reference data not found at {path} (set AVSM_SHARED to its location)")
    return path
