"""Names of the metrics and what each needs (used by ``avsm eval`` and the evaluation pipeline)."""
from __future__ import annotations

from typing import Dict, List, Tuple

__all__ = ["METRICS", "LOCATION_METRICS", "DISTRIBUTION_METRICS", "NEEDS", "resolve_metrics"]

#: metric name → what its second argument is: "fixations", "density"; the extra third input
#: ("other" fixations for shuffled AUC, "baseline" for information gain) is in :data:`NEEDS`.
METRICS: Dict[str, str] = {
    "auc_judd": "fixations",
    "auc_borji": "fixations",
    "auc_shuffled": "fixations",
    "nss": "fixations",
    "information_gain": "fixations",
    "cc": "density",
    "kld": "density",
    "sim": "density",
    "emd": "density",
}
NEEDS: Dict[str, str] = {"auc_shuffled": "other", "information_gain": "baseline"}
LOCATION_METRICS: Tuple[str, ...] = tuple(k for k, v in METRICS.items() if v == "fixations")
DISTRIBUTION_METRICS: Tuple[str, ...] = tuple(k for k, v in METRICS.items() if v == "density")


def resolve_metrics(text: str) -> List[str]:
    """``"all"`` or a comma-separated list of names (``"nss,cc"``) → the metric names, in table order.

    ``all`` is every metric except ``emd`` when POT is not installed.
    """
    names = [t.strip().lower() for t in str(text).split(",") if t.strip()]
    if not names:
        raise ValueError("metrics: expected 'all' or a comma-separated list of metric names, got nothing")
    if names == ["all"]:
        try:
            import ot  # noqa: F401
            return list(METRICS)
        except ImportError:
            return [m for m in METRICS if m != "emd"]
    unknown = [n for n in names if n not in METRICS]
    if unknown:
        raise ValueError(f"metrics: unknown metric {', '.join(unknown)}; expected 'all' or names from "
                         f"{', '.join(METRICS)}")
    return [m for m in METRICS if m in names]
