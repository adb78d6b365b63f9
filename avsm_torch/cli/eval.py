"""``avsm eval``: score saliency maps against eye-tracking data (MIT-benchmark metrics, planar or 360°)."""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Dict, List

from . import common

__all__ = ["add_parser", "run", "format_table"]


def add_parser(subparsers: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Register ``avsm eval``."""
    from ..pipeline.evaluation import BASELINES, REGISTRATIONS

    p = subparsers.add_parser(
        "eval",
        help="score saliency maps against fixations (AUC, NSS, CC, KLD, SIM, IG, EMD)",
        description=(
            "Score saved saliency maps (--maps: a .npy stack of 'avsm run --save-maps', one .npy, or a folder "
            "of PNG/.npy maps) against fixations (--fixations: an MIT1003, CAT2000 or Salient360! folder, a "
            "Salient360! fixation list, or binary fixation maps as .npy or images), or run a zoo model over a "
            "data set (--model NAME --dataset DIR). Prints the score of every image and the mean."
        ),
    )
    src = p.add_argument_group("what to score (either --maps with --fixations, or --model with --dataset)")
    src.add_argument("--maps", metavar="DIR|FILE.npy", help="saved saliency maps")
    src.add_argument("--fixations", metavar="DIR|FILE", help="fixations for --maps")
    src.add_argument("--model", metavar="NAME", help="zoo model to run on the stimuli of --dataset")
    src.add_argument("--dataset", metavar="DIR", help="data-set folder (MIT1003 or CAT2000 layout, with stimuli)")
    p.add_argument("--metrics", default="all", metavar="LIST",
                   help="'all' (default) or a comma-separated list of auc_judd, auc_borji, auc_shuffled, nss, "
                        "information_gain, cc, kld, sim, emd (emd needs POT: pip install pot)")
    p.add_argument("--sphere", action="store_true",
                   help="equirectangular 360-degree maps: solid-angle (cos latitude) weighted metrics and "
                        "densities blurred on the sphere")
    p.add_argument("--size", type=common.parse_size, metavar="HxW",
                   help="grid of a Salient360! fixation list (normalised coordinates; default: the maps' size)")
    p.add_argument("--sigma", type=float, metavar="S",
                   help="blur of fixation points into a density where the data has none: pixels, or degrees "
                        "with --sphere (default: 2.5%% of the width; 3.34 degrees with --sphere)")
    p.add_argument("--baseline", choices=BASELINES, default="others",
                   help="information gain against the mean density of the other images (default) or uniform")
    p.add_argument("--registration", choices=REGISTRATIONS, default="size",
                   help="how a map of another size meets the fixation grid: 'size' (default, the benchmark's "
                        "imresize) or 'pyramid' (level-8 maps placed as the overlays place them)")
    p.add_argument("--seed", type=int, default=0, help="seed of the AUC-Borji and shuffled-AUC sampling (default: 0)")
    p.add_argument("--device", choices=common.DEVICES, default="cpu", help="device of --model (default: cpu)")
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of a table")
    p.set_defaults(func=run)
    return p


def _fmt(v: Any) -> str:
    return "nan" if isinstance(v, float) and math.isnan(v) else f"{v:.4f}"


def format_table(result: Dict[str, Any]) -> str:
    """The per-image scores and the mean as an aligned text table."""
    metrics: List[str] = result["metrics"]
    rows = [[r["name"], str(r["fixations"]), *(_fmt(r[m]) for m in metrics)] for r in result["images"]]
    rows.append([f"mean ({result['count']})", "", *(_fmt(result["mean"][m]) for m in metrics)])
    head = ["image", "fix", *metrics]
    width = [max(len(head[k]), *(len(r[k]) for r in rows)) for k in range(len(head))]

    def line(cells: List[str]) -> str:
        return "  ".join(c.ljust(width[0]) if k == 0 else c.rjust(width[k]) for k, c in enumerate(cells))

    rule = "  ".join("-" * n for n in width)
    return "\n".join([line(head), rule, *(line(r) for r in rows[:-1]), rule, line(rows[-1])])


def run(args: argparse.Namespace) -> int:
    """Run ``avsm eval``; returns the exit code."""
    from ..metrics.registry import resolve_metrics
    from ..pipeline.evaluation import evaluate, load_fixations, load_maps, pair_maps, predict_dataset

    saved = args.maps is not None or args.fixations is not None
    zoo = args.model is not None or args.dataset is not None
    if saved == zoo:
        raise common.UsageError("expected either --maps with --fixations, or --model with --dataset")
    if saved and (args.maps is None or args.fixations is None):
        raise common.UsageError("--maps and --fixations go together")
    if zoo and (args.model is None or args.dataset is None):
        raise common.UsageError("--model and --dataset go together")
    try:
        names = resolve_metrics(args.metrics)
    except ValueError as e:
        raise common.UsageError(f"--{e}") from None
    if "emd" in names:
        try:
            import ot  # noqa: F401
        except ImportError:
            raise common.UsageError("--metrics emd: needs POT (pip install pot)") from None
    if args.sigma is not None and not (math.isfinite(args.sigma) and args.sigma > 0):
        raise common.UsageError(f"--sigma: expected a positive width, got {args.sigma}")
    if zoo:
        from ..pipeline.image import check_model_name

        check_model_name(args.model)
        samples = load_fixations(args.dataset, args.size)
        pairs = predict_dataset(samples, args.model, device=args.device, progress=True)
    else:
        maps = load_maps(args.maps)
        size = args.size if args.size is not None else tuple(int(n) for n in maps[0][1].shape)
        pairs = pair_maps(maps, load_fixations(args.fixations, size))
    from tqdm import tqdm

    with tqdm(total=len(pairs), desc="avsm eval: scoring", unit="image", file=sys.stderr,
              disable=args.json or len(pairs) < 2) as bar:
        result = evaluate(pairs, names, sphere=args.sphere, sigma=args.sigma, baseline=args.baseline,
                          registration=args.registration, seed=args.seed, progress=bar.update)
    if args.json:
        print(json.dumps(result, indent=1, allow_nan=True))
    else:
        print(format_table(result))
    return 0
