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
- :data:`PROPOSAL_ARGS`: the ``proposals:`` section, the keywords of
  :class:`~avsm_torch.proposals.ProtoObjectProposer`; :func:`create_model` hands them to the model
  as ``model.proposal_options`` (:func:`proposal_options`), which
  ``ProtoObjectProposer.for_model`` reads.
- :data:`WEIGHT_TABLES`: keys whose value is a mapping of weights, replaced as a whole by an
  override (dotted ``"fusion.vsm_weights": {...}`` and nested ``fusion={"vsm_weights": {...}}``
  alike; ``"fusion.vsm_weights.color": 0.5`` changes one weight).

Every cast of a table validates its value: type (an integer key takes integers only, a boolean
key booleans only, a list key a list), range (finite numbers; kernel sizes and wavelengths > 0;
weights >= 0) and choices, and :func:`arguments` raises ``ValueError``/``TypeError`` naming the
dotted key, what it expects and the value given; :func:`check_together` checks the keys that
bound each other (``merge.collapse_level <= pyramid.levels``, the audio band below fs/2).

The itti1998 file's keys are the keywords of :func:`avsm_torch.itti.build_itti1998` themselves.
Overrides use the YAML's keys (dotted or nested); an unknown key raises ``ValueError`` naming it.
"""
from __future__ import annotations

import copy
import math
import numbers
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import yaml

from ..flow.motion import LAST_FRAME_OPTIONS
from ..proto.core import CHANNELS, STATIC_CHANNELS

__all__ = [
    "config_dir",
    "load_config",
    "merge_overrides",
    "flatten",
    "lookup",
    "check_fixed",
    "check_together",
    "Arg",
    "arguments",
    "WEIGHT_TABLES",
    "pyramid_factor",
    "proposal_options",
    "CORE_ARGS",
    "PROPOSAL_ARGS",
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
#: Keys whose value is a mapping of weights (an override replaces the mapping as a whole).
WEIGHT_TABLES = ("fusion.vsm_weights", "fusion.avsm1_weights", "fusion.avsm2_weights")


class Arg(NamedTuple):
    """One YAML key and where it goes: ``cast(value)`` is the constructor keyword ``name``.

    ``name`` None: the key selects the model family (``fusion.mode``); ``cast`` only validates it.
    """

    key: str
    name: Optional[str]
    cast: Callable[[Any], Any]


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _bounds(lo: Optional[float], hi: Optional[float], lo_open: bool, hi_open: bool) -> str:
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {hi:g}")
    return " and ".join(parts)


def _real(lo: Optional[float] = None, hi: Optional[float] = None, lo_open: bool = False,
          hi_open: bool = False) -> Callable[[Any], float]:
    """A finite real number in the given range (strings and booleans are refused)."""
    what = "a finite number" + (" " + _bounds(lo, hi, lo_open, hi_open) if lo is not None or hi is not None else "")

    def cast(v: Any) -> float:
        if not _is_number(v):
            raise TypeError(f"expected {what}, got {v!r} ({type(v).__name__})")
        x = float(v)
        if not math.isfinite(x) or (lo is not None and (x <= lo if lo_open else x < lo)) or (
                hi is not None and (x >= hi if hi_open else x > hi)):
            raise ValueError(f"expected {what}, got {v!r}")
        return x

    return cast


def _integer(lo: Optional[int] = None, hi: Optional[int] = None) -> Callable[[Any], int]:
    """An integer in [lo, hi] (a float with a fraction, a string or a boolean is refused; 8.0 is 8)."""
    what = "an integer" + (" " + _bounds(lo, hi, False, False) if lo is not None or hi is not None else "")

    def cast(v: Any) -> int:
        if not _is_number(v) or not math.isfinite(float(v)) or float(v) != int(v):
            raise TypeError(f"expected {what}, got {v!r}" + ("" if _is_number(v) else f" ({type(v).__name__})"))
        i = int(v)
        if (lo is not None and i < lo) or (hi is not None and i > hi):
            raise ValueError(f"expected {what}, got {v!r}")
        return i

    return cast


def _boolean(v: Any) -> bool:
    if not isinstance(v, bool):
        raise TypeError(f"expected true or false, got {v!r} ({type(v).__name__})")
    return v


def _text(v: Any) -> str:
    if not isinstance(v, str):
        raise TypeError(f"expected a string, got {v!r} ({type(v).__name__})")
    return v


def _sequence(item: Callable[[Any], Any], length: Optional[int] = None, nonempty: bool = True,
              distinct: bool = False) -> Callable[[Any], Tuple[Any, ...]]:
    """A list (or tuple) of values each passing ``item``."""
    what = "a list" + (f" of {length} values" if length is not None else (" of one or more values" if nonempty else ""))

    def cast(v: Any) -> Tuple[Any, ...]:
        if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (list, tuple)):
            raise TypeError(f"expected {what}, got {v!r} ({type(v).__name__})")
        if (length is not None and len(v) != length) or (nonempty and len(v) == 0):
            raise ValueError(f"expected {what}, got {list(v)!r}")
        out = []
        for i, x in enumerate(v):
            try:
                out.append(item(x))
            except (TypeError, ValueError) as e:
                raise type(e)(f"item {i}: {e}") from None
        if distinct and len(set(out)) != len(out):
            raise ValueError(f"expected distinct values, got {list(v)!r}")
        return tuple(out)

    return cast


def _names(choices: Tuple[str, ...]) -> Callable[[Any], Tuple[str, ...]]:
    """A non-empty list of distinct names from ``choices``."""
    def item(x: Any) -> str:
        if x not in choices:
            raise ValueError(f"expected one of {list(choices)}, got {x!r}")
        return str(x)

    return _sequence(item, distinct=True)


def _weights(v: Any) -> Dict[str, float]:
    """A mapping name → weight >= 0 (finite), not all zero (the names are checked by the fusion)."""
    if not isinstance(v, Mapping):
        raise TypeError(f"expected a mapping of name: weight, got {v!r} ({type(v).__name__})")
    out: Dict[str, float] = {}
    for k, w in v.items():
        try:
            out[str(k)] = _real(0.0)(w)
        except (TypeError, ValueError) as e:
            raise type(e)(f"weight of {k!r}: {e} (weights are non-negative)") from None
    if not any(w > 0 for w in out.values()):
        raise ValueError(f"expected at least one positive weight, got {dict(v)!r}")
    return out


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
        if not isinstance(v, str) or v not in choices:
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
    Arg("channels", "channels", _names(CHANNELS)),
    Arg("orientations_deg", "orientations_deg", _sequence(_real(), distinct=True)),
    Arg("color.lum_mask_frac", "lum_mask_frac", _real(0.0, 1.0)),
    Arg("pyramid.levels", "levels", _integer(1, 64)),
    Arg("resize.antialias", "resize_antialias", _boolean),
    Arg("resize.boundary", "resize_boundary", _one_of("resize.boundary", ("mirror", "clamp"))),
    Arg("resize.variant", "resize_variant", _one_of("resize.variant", ("matlab", "octave_native"))),
    Arg("cs.zero_cross_radius", "cs_zero_cross_radius", _real(0.0, lo_open=True)),
    Arg("cs.surround_ratio", "cs_surround_ratio", _real(1.0, lo_open=True)),
    Arg("cs.halfsize_factor", "cs_halfsize_factor", _real(0.0, lo_open=True)),
    Arg("edge.lambda", "edge_lambda", _real(0.0, lo_open=True)),
    Arg("edge.sigma_factor", "edge_sigma_factor", _real(0.0, lo_open=True)),
    Arg("edge.gamma", "edge_gamma", _real(0.0, lo_open=True)),
    Arg("gabor.nstds", "gabor_nstds", _real(0.0, lo_open=True)),
    Arg("ori_cs.lambda", "ori_lambda", _real(0.0, lo_open=True)),
    Arg("ori_cs.sigma_factor", "ori_sigma_factor", _real(0.0, lo_open=True)),
    Arg("ori_cs.gamma", "ori_gamma", _real(0.0, lo_open=True)),
    Arg("norm.M", "norm_m", _real(0.0, lo_open=True)),
    Arg("bo.vm_halfsize_factor", "bo_vm_halfsize_factor", _real(0.0, lo_open=True)),
    Arg("bo.scale_weight_base", "bo_scale_weight_base", _real(0.0, lo_open=True)),
    Arg("bo.alpha", "bo_alpha", _real(0.0)),
    Arg("bo.w_opp", "bo_w_opp", _real(0.0)),
    Arg("group.w_b", "group_w_b", _real(0.0)),
    Arg("merge.collapse_level", "collapse_level", _integer(1, 64)),
)

#: Russell2014 (russell2014.yaml): the core, and the reference combination.
RUSSELL_ARGS: Tuple[Arg, ...] = (Arg("channels", "channels", _names(STATIC_CHANNELS)),) + CORE_ARGS[1:] + (
    Arg("fusion.mode", None, _one_of("fusion.mode", ("reference",))),
    Arg("fusion.reference_weight", "reference_weight", _real(0.0, lo_open=True)),
)

#: AVSMNet (vsm, asm, avsm1-3.yaml): the core, the seed fusion, motion and audio.
AVSM_ARGS: Tuple[Arg, ...] = CORE_ARGS + (
    Arg("output", "output", _one_of("output", ("vsm", "asm", "avsm1", "avsm2", "avsm3"))),
    Arg("fusion.mode", None, _one_of("fusion.mode", ("seed",))),
    Arg("fusion.reference_weight", None, _only("fusion.reference_weight", 1.0 / 3.0, "inherited; the seed fusion does not use it")),
    Arg("fusion.vsm_weights", "vsm_weights", _weights),
    Arg("fusion.avsm1_weights", "avsm1_weights", _weights),
    Arg("fusion.avsm2_weights", "avsm2_weights", _weights),
    Arg("fusion.avsm3_rescale", "avsm3_rescale", _boolean),
    Arg("fusion.final_rescale", "final_rescale", _boolean),
    Arg("fusion.conspicuity_norm_before_rescale", "conspicuity_norm_before_rescale", _boolean),
    Arg("fusion.absent_channel", "absent", _one_of("fusion.absent_channel", ("renormalize", "zero"))),
    Arg("motion.estimator", "flow_backend", _text),
    Arg("motion.last_frame", "last_frame", _one_of("motion.last_frame", LAST_FRAME_OPTIONS)),
    Arg("audio.fs", "audio_fs", _real(0.0, lo_open=True)),
    Arg("audio.band_hz", "audio_band", _sequence(_real(0.0), length=2)),
    Arg("audio.grid", "audio_grid", _sequence(_integer(2), length=2)),
    Arg("audio.azimuth_origin", "audio_azimuth_origin", _real()),
    Arg("audio.beam", "audio_beam", _one_of("audio.beam", ("pwd", "maxre", "cardioid"))),
    Arg("audio.max_order", "audio_max_order", _integer(1)),
    Arg("audio.array", "array", _array),
    Arg("audio.array_order", "array_order", _optional(_integer(1))),
    Arg("audio.radial_filter", "radial_filter", _one_of("audio.radial_filter", ("softlimit", "tikhonov"))),
    Arg("audio.max_gain_db", "max_gain_db", _real(0.0, lo_open=True)),
    Arg("audio.projection", "projection", _one_of("audio.projection", ("equirectangular", "mercator"))),
    Arg("audio.yaw", "yaw", _real()),
    Arg("audio.azimuth_direction", "azimuth_direction", _one_of("audio.azimuth_direction", ("left", "right"))),
    Arg("audio.mercator_lat_top", "mercator_lat_top", _optional(_real(0.0, math.pi / 2, lo_open=True, hi_open=True))),
    Arg("frame_size", "frame_size", _optional(_sequence(_integer(1), length=2))),
)


#: The ``proposals:`` section (russell2014.yaml, inherited by AVSMNet's files): keywords of
#: :class:`~avsm_torch.proposals.ProtoObjectProposer`.
PROPOSAL_ARGS: Tuple[Arg, ...] = (
    Arg("proposals.max_proposals", "max_proposals", _integer(1)),
    Arg("proposals.iou_threshold", "iou_threshold", _real(0.0, 1.0, lo_open=True)),
    Arg("proposals.min_size", "min_size", _real(0.0)),
    Arg("proposals.levels", "levels", _integer(1)),
    Arg("proposals.fine_cells", "fine_cells", _real(0.0, lo_open=True)),
    Arg("proposals.n_thresholds", "n_thresholds", _integer(1)),
    Arg("proposals.threshold_range", "threshold_range", _sequence(_real(0.0, 1.0), length=2)),
    Arg("proposals.channel_maps", "channel_maps", _boolean),
    Arg("proposals.region_cells", "region_cells", _real(0.0, lo_open=True)),
    Arg("proposals.ring", "ring", _real(0.0)),
    Arg("proposals.tight_frac", "tight_frac", _real(0.0, 0.5, lo_open=True)),
    Arg("proposals.vote_iou", "vote_iou", _real(0.0, 1.0, hi_open=True)),
    Arg("proposals.inside_power", "inside_power", _real(0.0)),
    Arg("proposals.contrast_power", "contrast_power", _real(0.0)),
    Arg("proposals.tight_power", "tight_power", _real(0.0)),
    Arg("proposals.max_area", "max_area", _real(0.0, 1.0, lo_open=True)),
    Arg("proposals.enclosed_grow", "enclosed_grow", _real(0.0)),
    Arg("proposals.enclosed_cuts", "enclosed_cuts", _integer(0)),
    Arg("proposals.enclosed_channels", "enclosed_channels", _boolean),
    Arg("proposals.hollow_power", "hollow_power", _real(0.0)),
    Arg("proposals.hollow_floor", "hollow_floor", _real(0.0, 1.0, hi_open=True)),
    Arg("proposals.contrast_floor", "contrast_floor", _real(0.0, 1.0, hi_open=True)),
    Arg("proposals.hollow_size", "hollow_size", _real(0.0)),
    Arg("proposals.quiet_cuts", "quiet_cuts", _sequence(_real(0.0, lo_open=True), nonempty=False)),
    Arg("proposals.quiet_smooth", "quiet_smooth", _integer(1)),
    Arg("proposals.quiet_sides", "quiet_sides", _integer(0)),
    Arg("proposals.nms_prefix", "nms_prefix", _integer(0)),
)


def proposal_options(cfg: Mapping[str, Any]) -> Dict[str, Any]:
    """ProtoObjectProposer keywords from a configuration's ``proposals:`` section ({} without one);
    each value validated, errors naming the dotted key."""
    if "proposals" not in cfg:
        return {}
    out: Dict[str, Any] = {}
    for a in PROPOSAL_ARGS:
        try:
            value = a.cast(lookup(cfg, a.key))
        except (TypeError, ValueError) as e:
            raise type(e)(f"{a.key}: {e}") from None
        if a.name is not None:
            out[a.name] = list(value) if isinstance(value, tuple) else value
    return out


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
    """Constructor keywords from a configuration: every row of ``table``, then :data:`DERIVED`.

    Raises:
        ValueError, TypeError: a value its key does not take, naming the dotted key.
    """
    out: Dict[str, Any] = {}
    for a in table:
        try:
            value = a.cast(lookup(cfg, a.key))
        except (TypeError, ValueError) as e:
            msg = str(e)
            raise type(e)(msg if msg.startswith(a.key + ":") else f"{a.key}: {msg}") from None
        if a.name is not None:
            out[a.name] = value
    for name, (_, derive) in DERIVED.items():
        out[name] = derive(cfg)
    check_together(cfg)
    return out


def check_together(cfg: Mapping[str, Any]) -> None:
    """Raise ``ValueError`` naming both keys where two keys bound each other."""
    flat = flatten(cfg)
    levels, collapse = flat.get("pyramid.levels"), flat.get("merge.collapse_level")
    if levels is not None and collapse is not None and int(collapse) > int(levels):
        raise ValueError(f"merge.collapse_level: expected <= pyramid.levels = {int(levels)}, got {collapse!r} "
                         f"(lower merge.collapse_level together with pyramid.levels)")
    band, fs = flat.get("audio.band_hz"), flat.get("audio.fs")
    if band is not None and fs is not None:
        lo, hi = float(band[0]), float(band[1])
        if not lo < hi <= float(fs) / 2:
            raise ValueError(f"audio.band_hz: expected [low, high] with low < high <= audio.fs / 2 = {float(fs) / 2:g} Hz, "
                             f"got {list(band)!r}")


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
    """Nested dict → {"a.b": value}; the mappings of :data:`WEIGHT_TABLES` stay values."""
    out: Dict[str, Any] = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and key not in WEIGHT_TABLES:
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
        if isinstance(v, Mapping) and k not in WEIGHT_TABLES:  # nested: its keys are named in full ("audio.yaw")
            flat.update(flatten(v, k + "."))
        else:
            flat[k] = v
    for k in [k for k in flat if k not in known and k.rpartition(".")[0] in WEIGHT_TABLES and k.rpartition(".")[0] in known]:
        table, _, item = k.rpartition(".")  # one weight of a table: "fusion.vsm_weights.color"
        merged = dict(flat.get(table, lookup(cfg, table)))
        merged[item] = flat.pop(k)
        flat[table] = merged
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
