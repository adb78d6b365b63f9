"""Build the API reference (mkdocs + mkdocstrings, ``mkdocs.yml``) with warnings as errors.

    pip install ".[docs]" && python tools/build_docs.py [--out DIR]

Exit status: mkdocs' (non-zero on any warning: a broken reference, a docstring griffe cannot
parse, a parameter documented but absent from the signature, ...).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default=str(ROOT / "site"), help="output folder (./site)")
    args = p.parse_args(argv)
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--clean", "-f", str(ROOT / "mkdocs.yml"), "-d", args.out]
    return subprocess.call(cmd, cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main())
