"""Salient360!-style fixation list on the ground-truth sources of ``avsm demo`` (for ``avsm eval``).

    python tools/truth_fixations.py avsm_out/demo/input/truth.json fixations.csv [--ring 6] [--shuffle SEED]

Each analysis frame gets fixations on every object of ``truth.json`` (loudspeaker, ball, drone):
its centre and ``--ring`` points on a circle of half its radius. ``--shuffle SEED`` keeps the
count per frame but moves every fixation to a direction drawn uniformly on the sphere, the null
against which a saliency map scores chance (AUC 0.5, NSS 0). The list has the Salient360! video
columns: Idx, longitude, latitude (both normalised to [0, 1]), start time, duration, start frame,
end frame.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("truth", type=Path, help="truth.json written by avsm demo")
    ap.add_argument("out", type=Path, help="fixation list to write (.csv)")
    ap.add_argument("--ring", type=int, default=6, help="points on a half-radius circle per object (default 6)")
    ap.add_argument("--shuffle", type=int, default=None, metavar="SEED",
                    help="directions uniform on the sphere instead (same count per frame)")
    args = ap.parse_args()
    truth = json.loads(args.truth.read_text())
    h, w = truth["size"]
    rate = float(truth["rate"])
    rng = np.random.default_rng(args.shuffle) if args.shuffle is not None else None
    lines = ["Idx, longitude, latitude, start time, duration, start frame, end frame"]
    idx = 0
    for fr in truth["frames"]:
        k = int(fr["frame"])
        for obj in fr["objects"].values():
            pts = [(obj["u"], obj["v"])]
            r = 0.5 * obj["radius_px"]
            pts += [(obj["u"] + r * math.cos(2 * math.pi * j / args.ring), obj["v"] + r * math.sin(2 * math.pi * j / args.ring))
                    for j in range(args.ring)]
            for u, v in pts:
                if rng is None:
                    x, y = ((u + 0.5) / w) % 1.0, min(max((v + 0.5) / h, 0.0), 1.0)
                else:  # uniform on the sphere: longitude uniform, sin(latitude) uniform
                    x, y = rng.uniform(), 0.5 - math.asin(rng.uniform(-1.0, 1.0)) / math.pi
                lines.append(f"{idx}, {x:.6f}, {y:.6f}, {k / rate:.3f}, {1 / rate:.3f}, {k}, {k}")
                idx += 1
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {idx} fixations on {len(truth['frames'])} frames to {args.out}")


if __name__ == "__main__":
    main()
