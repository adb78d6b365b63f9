"""Builders of the zoo's models from their YAML configurations.

Each builder passes the configuration through its table of :mod:`avsm_torch.models.config`
(``arguments(cfg, TABLE)``): the tables, not the builders, say where every key goes.
"""
from __future__ import annotations

from typing import Any, Dict

from .config import AVSM_ARGS, META, RUSSELL_ARGS, arguments
from .fusion import OUTPUTS
from .registry import register_model
from .russell import Russell2014

__all__ = ["build_russell2014", "build_itti1998_model"]


@register_model("russell2014", RUSSELL_ARGS)
def build_russell2014(cfg: Dict[str, Any]) -> Russell2014:
    """Russell et al. 2014 (channels from ``channels``, reference combination)."""
    return Russell2014(**arguments(cfg, RUSSELL_ARGS))


def _register_avsm(name: str) -> None:
    @register_model(name, AVSM_ARGS)
    def build(cfg: Dict[str, Any]):
        from .avsm import AVSMNet

        return AVSMNet(**arguments(cfg, AVSM_ARGS))

    build.__name__ = f"build_{name}"
    build.__doc__ = f"AVSMNet configured as {name!r} (configs/{name}.yaml)."


for _name in OUTPUTS:
    _register_avsm(_name)


@register_model("itti1998")
def build_itti1998_model(cfg: Dict[str, Any]):
    """Itti, Koch & Niebur (1998) as D. Walther's SaliencyToolbox computes it by default.

    The file's keys are :func:`~avsm_torch.itti.build_itti1998`'s keywords (all but :data:`META`).
    """
    from ..itti import build_itti1998

    return build_itti1998(**{k: v for k, v in cfg.items() if k not in META})
