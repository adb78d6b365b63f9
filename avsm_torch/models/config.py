"""Zoo configurations: YAML files shipped with the package, override merging and validation."""
from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any, Dict, List, Mapping

import yaml

__all__ = ["config_dir", "load_config", "merge_overrides", "flatten", "FIXED"]

# Keys that document a choice of the reference; only this value is implemented.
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
}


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
        if isinstance(v, Mapping) and isinstance(cfg.get(k), Mapping):
            flat.update(flatten(v, k + "."))
        else:
            flat[k] = v
    unknown: List[str] = [k for k in flat if k not in known]
    if unknown:
        raise ValueError(
            f"overrides: unknown key(s) {unknown} for model {model!r}; valid keys are {sorted(known)}"
        )
    for k, v in flat.items():
        if k in FIXED and v != FIXED[k]:
            raise ValueError(f"{k}: only {FIXED[k]!r} is implemented (the reference's choice), got {v!r}")
        node = out
        parts = k.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = v
    return out
