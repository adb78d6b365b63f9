"""Zoo configurations: YAML files shipped with the package, override merging and validation.

Every key of a zoo YAML has one destination, written down once in this module:

- :data:`CORE_ARGS`, :data:`RUSSELL_ARGS`, :data:`AVSM_ARGS`: declarative tables ``Arg(key, name,
  cast)``: the value at ``key`` is passed, as ``cast(value)``, to the keyword ``name`` of the
  model's constructor (the keywords of :class:`~avsm_torch.proto.core.ProtoObjectCore` through
  the model's ``**core``). :func:`arguments` applies a table to a configuration.
- :data:`DERIVED`: keys read together to compute one argument, once, here
  (:func:`pyramid_factor`: the pyramid factor from ``pyramid.mode``).
- :data:`FIXED`: keys that document a choice of the reference (marked ``(fixed)`` in the YAML);
  only that value is implemented and any other raises.
- :data:`META`: what the registry itself reads (``name``, ``description``, ``dtype``).

The itti1998 file's keys are the keywords of :func:`avsm_torch.itti.build_itti1998` themselves.
Overrides use the YAML's keys (dotted or nested); an unknown key raises ``ValueError`` naming it.
"""
from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import yaml

from ..flow.motion import LAST_FRAME_OPTIONS

__all__ = [
    "config_dir",
    "load_config",
    "merge_overrides",
    "flatten",
    "lookup",
    "check_fixed",
    "Arg",
    "arguments",
    "pyramid_factor",
    "CORE_ARGS",
    "RUSSELL_ARGS",
    "AVSM_ARGS",
    "DERIVED",
    "FIXED",
    "META",
]

# Keys that document a choice of the reference (or a value the code takes as given); only
# this value is implemented.
FIXED: Dict[str, Any] = {
    "input.rescale": "global_minmax",
    "resize.kernel": "cubic",
    "cs.padding": "replicate",
    "gabor.normalize": "unit_area_mean_free",
    "norm.thresh_frac": 0.1,
    "norm.neighbourhood": "4_connected_interior",
    "bo.vm_padding": "zero",
    "bo.scale_resize": "nearest",
    "group.pad_excitatory": "replicate",
    "group.pad_inhibitory": "max",
    "group.wta_tie": "lowest_index",
    "merge.resize": "cubic",
    "threshold.high_salience": 0.75,  # the isocontour level of the overlays (cli.common.CONTOUR_LEVEL)
    "threshold.contour_tol": 0.02,
    "audio.frame_len": 4410,  # the models take audio frames of any length; avsm run cuts fs / rate
}

#: Keys the registry reads itself (``dtype``: the precision :func:`create_model` casts to).
META = ("name", "description", "dtype")


class Arg(NamedTuple):
    """One YAML key and where it goes: ``cast(value)`` is the constructor keyword ``name``.

    ``name`` None: the key selects the model family (``fusion.mode``); ``cast`` only validates it.
    """

    key: str
    name: Optional[str]
    cast: Callable[[Any], Any]


def _floats(v: Sequence[Any]) -> Tuple[float, ...]:
    return tuple(float(x) for x in v)


def _ints(v: Sequence[Any]) -> Tuple[int, ...]:
    return tuple(int(x) for x in v)


def _optional(cast: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def opt(v: Any) -> Any:
        return None if v is None else cast(v)

    return opt


def _array(v: Any) -> Any:
    """``audio.array``: a preset name, None, or a layout .json file (read into an ArrayGeometry)."""
    if isinstance(v, str) and v.lower().endswith(".json"):
        from ..audio import ArrayGeometry

        return ArrayGeometry.from_json(v)
    return v


def _one_of(key: str, choices: Tuple[str, ...]) -> Callable[[Any], str]:
    def check(v: Any) -> str:
        if v not in choices:
            raise ValueError(f"{key}: expected one of {choices}, got {v!r}")
        return str(v)

    return check


def _only(key: str, value: Any, why: str) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        if v != value:
            raise ValueError(f"{key}: only {value!r} has a meaning here ({why}), got {v!r}")
        return v

    return check


#: Keys every proto-object model shares: its channels, the colour feature and the core (all but
#: ``channels`` and ``lum_mask_frac`` are ProtoObjectCore's keywords).
CORE_ARGS: Tuple[Arg, ...] = (
    Arg("channels", "channels", tuple),
    Arg("orientations_deg", "orientations_deg", _floats),
    Arg("color.lum_mask_frac", "lum_mask_frac", float),
    Arg("pyramid.levels", "levels", int),
    Arg("resize.antialias", "resize_antialias", bool),
    Arg("resize.boundary", "resize_boundary", str),
    Arg("resize.variant", "resize_variant", str),
    Arg("cs.zero_cross_radius", "cs_zero_cross_radius", float),
    Arg("cs.surround_ratio", "cs_surround_ratio", float),
    Arg("cs.halfsize_factor", "cs_halfsize_factor", float),
    Arg("edge.lambda", "edge_lambda", float),
    Arg("edge.sigma_factor", "edge_sigma_factor", float),
    Arg("edge.gamma", "edge_gamma", float),
    Arg("gabor.nstds", "gabor_nstds", float),
    Arg("ori_cs.lambda", "ori_lambda", float),
    Arg("ori_cs.sigma_factor", "ori_sigma_factor", float),
    Arg("ori_cs.gamma", "ori_gamma", float),
    Arg("norm.M", "norm_m", float),
    Arg("bo.vm_halfsize_factor", "bo_vm_halfsize_factor", float),
    Arg("bo.scale_weight_base", "bo_scale_weight_base", float),
    Arg("bo.alpha", "bo_alpha", float),
    Arg("bo.w_opp", "bo_w_opp", float),
    Arg("group.w_b", "group_w_b", float),
    Arg("merge.collapse_level", "collapse_level", int),
)

#: Russell2014 (russell2014.yaml): the core, and the reference combination.
RUSSELL_ARGS: Tuple[Arg, ...] = CORE_ARGS + (
    Arg("fusion.mode", None, _one_of("fusion.mode", ("reference",))),
    Arg("fusion.reference_weight", "reference_weight", float),
)

#: AVSMNet (vsm, asm, avsm1-3.yaml): the core, the seed fusion, motion and audio.
AVSM_ARGS: Tuple[Arg, ...] = CORE_ARGS + (
    Arg("output", "output", str),
    Arg("fusion.mode", None, _one_of("fusion.mode", ("seed",))),
    Arg("fusion.reference_weight", None, _only("fusion.reference_weight", 1.0 / 3.0, "inherited; the seed fusion does not use it")),
    Arg("fusion.vsm_weights", "vsm_weights", dict),
    Arg("fusion.avsm1_weights", "avsm1_weights", dict),
    Arg("fusion.avsm2_weights", "avsm2_weights", dict),
    Arg("fusion.avsm3_rescale", "avsm3_rescale", bool),
    Arg("fusion.final_rescale", "final_rescale", bool),
    Arg("fusion.conspicuity_norm_before_rescale", "conspicuity_norm_before_rescale", bool),
    Arg("fusion.absent_channel", "absent", str),
    Arg("motion.estimator", "flow_backend", str),
    Arg("motion.last_frame", "last_frame", _one_of("motion.last_frame", LAST_FRAME_OPTIONS)),
    Arg("audio.fs", "audio_fs", float),
    Arg("audio.band_hz", "audio_band", _floats),
    Arg("audio.grid", "audio_grid", _ints),
    Arg("audio.azimuth_origin", "audio_azimuth_origin", float),
    Arg("audio.beam", "audio_beam", str),
    Arg("audio.max_order", "audio_max_order", int),
    Arg("audio.array", "array", _array),
    Arg("audio.array_order", "array_order", _optional(int)),
    Arg("audio.radial_filter", "radial_filter", str),
    Arg("audio.max_gain_db", "max_gain_db", float),
    Arg("audio.projection", "projection", str),
    Arg("audio.yaw", "yaw", float),
    Arg("audio.azimuth_direction", "azimuth_direction", str),
    Arg("audio.mercator_lat_top", "mercator_lat_top", _optional(float)),
    Arg("frame_size", "frame_size", _optional(_ints)),
)


def pyramid_factor(pyramid: Mapping[str, Any]) -> float:
    """The factor a ``pyramid`` section selects: ``factor_half`` for mode "half", ``factor_full`` for "full"."""
    mode = pyramid["mode"]
    if mode not in ("half", "full"):
        raise ValueError(f"pyramid.mode: expected 'half' or 'full', got {mode!r}")
    return float(pyramid["factor_half"] if mode == "half" else pyramid["factor_full"])


#: Keys read together to compute one argument: argument name -> (keys, function of the configuration).
DERIVED: Dict[str, Tuple[Tuple[str, ...], Callable[[Mapping[str, Any]], Any]]] = {
    "factor": (("pyramid.mode", "pyramid.factor_half", "pyramid.factor_full"), lambda cfg: pyramid_factor(cfg["pyramid"])),
}


def lookup(cfg: Mapping[str, Any], key: str) -> Any:
    """The value at dotted ``key`` of a nested configuration."""
    node: Any = cfg
    for part in key.split("."):
        node = node[part]
    return node


def arguments(cfg: Mapping[str, Any], table: Sequence[Arg]) -> Dict[str, Any]:
    """Constructor keywords from a configuration: every row of ``table``, then :data:`DERIVED`."""
    out: Dict[str, Any] = {}
    for a in table:
        value = a.cast(lookup(cfg, a.key))
        if a.name is not None:
            out[a.name] = value
    for name, (_, derive) in DERIVED.items():
        out[name] = derive(cfg)
    return out


def check_fixed(cfg: Mapping[str, Any]) -> None:
    """Raise ``ValueError`` naming a (fixed) key whose value is not the implemented one."""
    flat = flatten(cfg)
    for k, v in FIXED.items():
        if k in flat and flat[k] != v:
            raise ValueError(f"{k}: only {v!r} is implemented (a (fixed) key), got {flat[k]!r}")


def config_dir() -> Path:
    """Folder holding the zoo's YAML files (inside the installed package, or the checkout)."""
    try:
        packaged = Path(str(resources.files("avsm_torch.configs")))
        if packaged.is_dir() and any(packaged.glob("*.yaml")):
            return packaged
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parents[2] / "configs"


def load_config(name: str, _seen: tuple = ()) -> Dict[str, Any]:
    """The YAML configuration of zoo model ``name`` as a nested dict.

    A file may start from another one with ``base: <name>``: the base is loaded first and the
    file's own keys are deep-merged over it.
    """
    path = config_dir() / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"name: no configuration file for model {name!r} (looked for {path.name})")
    with open(path, "r", encoding="utf-8") as fh:
        cfg = yaml.safe_load(fh)
    if not isinstance(cfg, dict):
        raise ValueError(f"{path.name}: expected a mapping at the top level, got {type(cfg).__name__}")
    base = cfg.pop("base", None)
    if base is not None:
        if base in _seen or base == name:
            raise ValueError(f"{path.name}: circular 'base' chain {list(_seen) + [name, base]}")
        cfg = _deep_merge(load_config(base, _seen + (name,)), cfg)
    return cfg


def _deep_merge(base: Dict[str, Any], top: Mapping[str, Any]) -> Dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in top.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def flatten(cfg: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Nested dict → {"a.b": value}."""
    out: Dict[str, Any] = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def merge_overrides(cfg: Dict[str, Any], overrides: Mapping[str, Any], model: str) -> Dict[str, Any]:
    """Apply overrides given with the YAML's keys (dotted, or nested dicts); unknown keys raise."""
    out = copy.deepcopy(cfg)
    known = flatten(cfg)
    flat: Dict[str, Any] = {}
    for k, v in overrides.items():
        if isinstance(v, Mapping):  # nested: its keys are named in full ("audio.yaw")
            flat.update(flatten(v, k + "."))
        else:
            flat[k] = v
    unknown: List[str] = [k for k in flat if k not in known]
    if unknown:
        raise ValueError(
            f"overrides: unknown key(s) {unknown} for model {model!r}; valid keys are {sorted(known)}"
        )
    for k, v in flat.items():
        node = out
        parts = k.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = v
    check_fixed(out)
    return out
