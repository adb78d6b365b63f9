"""avsm_torch benchmarks: every part prints figures measured in this run, with ratios to a
baseline where one exists (the reference implementation, OpenCV, a dense formulation).

    python tools/bench.py                 # all parts, 2 CPU threads
    python tools/bench.py core audio      # selected parts
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

PARTS = ["core", "audio", "motion", "avsm", "proposals", "itti", "io", "run"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("parts", nargs="*", default=PARTS, help=f"parts to run (default: all of {PARTS})")
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    args = ap.parse_args(argv)
    for part in args.parts:
        if part not in PARTS:
            ap.error(f"unknown part {part!r}; choose from {PARTS}")
        try:
            mod = importlib.import_module(f"bench_{part}")
        except ModuleNotFoundError as exc:
            print(f"== {part}: not available ({exc}) ==")
            continue
        t0 = time.perf_counter()
        mod.run(threads=args.threads)
        print(f"-- {part} took {time.perf_counter() - t0:.1f} s\n", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
