"""Builders of the zoo's models from their YAML configurations."""
from __future__ import annotations

from typing import Any, Dict

from .registry import register_model
from .russell import Russell2014

__all__ = ["core_kwargs", "build_russell2014"]


def core_kwargs(cfg: Dict[str, Any]) -> Dict[str, Any]:
    """Map the YAML keys shared by proto-object models to ProtoObjectCore arguments."""
    pyr = cfg["pyramid"]
    mode = pyr["mode"]
    if mode not in ("half", "full"):
        raise ValueError(f"pyramid.mode: expected 'half' or 'full', got {mode!r}")
    return dict(
        orientations_deg=tuple(float(a) for a in cfg["orientations_deg"]),
        levels=int(pyr["levels"]),
        factor=float(pyr["factor_half"] if mode == "half" else pyr["factor_full"]),
        resize_boundary=cfg["resize"]["boundary"],
        resize_variant=cfg["resize"]["variant"],
        cs_zero_cross_radius=float(cfg["cs"]["zero_cross_radius"]),
        cs_surround_ratio=float(cfg["cs"]["surround_ratio"]),
        cs_halfsize_factor=float(cfg["cs"]["halfsize_factor"]),
        edge_lambda=float(cfg["edge"]["lambda"]),
        edge_sigma_factor=float(cfg["edge"]["sigma_factor"]),
        edge_gamma=float(cfg["edge"]["gamma"]),
        gabor_nstds=float(cfg["gabor"]["nstds"]),
        ori_lambda=float(cfg["ori_cs"]["lambda"]),
        ori_sigma_factor=float(cfg["ori_cs"]["sigma_factor"]),
        ori_gamma=float(cfg["ori_cs"]["gamma"]),
        norm_m=float(cfg["norm"]["M"]),
        bo_vm_halfsize_factor=float(cfg["bo"]["vm_halfsize_factor"]),
        bo_scale_weight_base=float(cfg["bo"]["scale_weight_base"]),
        bo_alpha=float(cfg["bo"]["alpha"]),
        bo_w_opp=float(cfg["bo"]["w_opp"]),
        group_w_b=float(cfg["group"]["w_b"]),
        collapse_level=int(cfg["merge"]["collapse_level"]),
    )


@register_model("russell2014")
def build_russell2014(cfg: Dict[str, Any]) -> Russell2014:
    """Russell et al. 2014 (channels from ``channels``, reference combination)."""
    return Russell2014(
        channels=tuple(cfg["channels"]),
        lum_mask_frac=float(cfg["color"]["lum_mask_frac"]),
        reference_weight=float(cfg["fusion"]["reference_weight"]),
        **core_kwargs(cfg),
    )
