"""Builders of the zoo's models from their YAML configurations."""
from __future__ import annotations

from typing import Any, Dict

from .registry import register_model
from .fusion import OUTPUTS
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


def _avsm_kwargs(cfg: Dict[str, Any]) -> Dict[str, Any]:
    fusion, audio, motion = cfg["fusion"], cfg["audio"], cfg["motion"]
    if fusion["mode"] != "seed":
        raise ValueError(f"fusion.mode: AVSM models use the seed fusion ('seed'), got {fusion['mode']!r}")
    if motion["last_frame"] not in ("reuse", "zero"):
        raise ValueError(f"motion.last_frame: expected 'reuse' or 'zero', got {motion['last_frame']!r}")
    array = audio["array"]
    if isinstance(array, str) and array.lower().endswith(".json"):
        from ..audio import ArrayGeometry

        array = ArrayGeometry.from_json(array)
    return dict(
        channels=tuple(cfg["channels"]),
        output=cfg["output"],
        vsm_weights=dict(fusion["vsm_weights"]),
        avsm1_weights=dict(fusion["avsm1_weights"]),
        avsm2_weights=dict(fusion["avsm2_weights"]),
        avsm3_rescale=bool(fusion["avsm3_rescale"]),
        final_rescale=bool(fusion["final_rescale"]),
        conspicuity_norm_before_rescale=bool(fusion["conspicuity_norm_before_rescale"]),
        absent=fusion["absent_channel"],
        lum_mask_frac=float(cfg["color"]["lum_mask_frac"]),
        flow_backend=motion["estimator"],
        audio_fs=float(audio["fs"]),
        audio_band=tuple(float(f) for f in audio["band_hz"]),
        audio_beam=audio["beam"],
        audio_grid=tuple(int(g) for g in audio["grid"]),
        audio_azimuth_origin=float(audio["azimuth_origin"]),
        audio_max_order=int(audio["max_order"]),
        array=array,
        array_order=None if audio["array_order"] is None else int(audio["array_order"]),
        radial_filter=audio["radial_filter"],
        max_gain_db=float(audio["max_gain_db"]),
        projection=audio["projection"],
        yaw=float(audio["yaw"]),
        azimuth_direction=audio["azimuth_direction"],
        mercator_lat_top=None if audio["mercator_lat_top"] is None else float(audio["mercator_lat_top"]),
        **core_kwargs(cfg),
    )


def _register_avsm(name: str) -> None:
    @register_model(name)
    def build(cfg: Dict[str, Any]):
        from .avsm import AVSMNet

        return AVSMNet(**_avsm_kwargs(cfg))

    build.__name__ = f"build_{name}"
    build.__doc__ = f"AVSMNet configured as {name!r} (configs/{name}.yaml)."


for _name in OUTPUTS:
    _register_avsm(_name)


@register_model("itti1998")
def build_itti1998_model(cfg: Dict[str, Any]):
    """Itti, Koch & Niebur (1998) as D. Walther's SaliencyToolbox computes it by default."""
    from ..itti import build_itti1998

    cfg = {k: v for k, v in cfg.items() if k not in ("name", "description", "dtype")}
    return build_itti1998(**cfg)
