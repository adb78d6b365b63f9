"""The model zoo: ``register_model``, ``create_model`` and ``list_models`` (timm-style)."""
from __future__ import annotations

import fnmatch
from typing import Any, Callable, Dict, List, Optional, Sequence

import torch
from torch import nn

from .config import Arg, arguments, load_config, merge_overrides, proposal_options

__all__ = ["register_model", "create_model", "list_models", "get_config"]

Builder = Callable[[Dict[str, Any]], nn.Module]
_REGISTRY: Dict[str, Builder] = {}
_TABLES: Dict[str, Sequence[Arg]] = {}
_DTYPES = {"float32": torch.float32, "float64": torch.float64, "float16": torch.float16, "bfloat16": torch.bfloat16}


def register_model(name: str, args: Optional[Sequence[Arg]] = None) -> Callable[[Builder], Builder]:
    """Decorator registering ``builder(cfg) -> nn.Module`` under ``name``.

    ``args``: the model's key table (:mod:`avsm_torch.models.config`); :func:`get_config`
    validates every configuration with it.
    """

    def deco(fn: Builder) -> Builder:
        if name in _REGISTRY:
            raise ValueError(f"name: model {name!r} is already registered")
        _REGISTRY[name] = fn
        if args is not None:
            _TABLES[name] = tuple(args)
        return fn

    return deco


def list_models(pattern: str = "*") -> List[str]:
    """Registered model names matching a shell-style ``pattern``, sorted."""
    return sorted(n for n in _REGISTRY if fnmatch.fnmatch(n, pattern))


def get_config(name: str, **overrides: Any) -> Dict[str, Any]:
    """The model's configuration (its YAML) with ``overrides`` applied and validated.

    Raises:
        ValueError, TypeError: an unknown model or key, or a value its key does not take (the
            message names the dotted key, what it expects and the value).
    """
    if name not in _REGISTRY:
        raise ValueError(f"name: unknown model {name!r}; available: {list_models()}")
    cfg = merge_overrides(load_config(name), overrides, name)
    dtype = cfg.get("dtype", "float32")
    if dtype not in _DTYPES:
        raise ValueError(f"dtype: expected one of {list(_DTYPES)}, got {dtype!r}")
    if name in _TABLES:
        arguments(cfg, _TABLES[name])
    return cfg


def create_model(name: str, compile: bool = False, **overrides: Any) -> nn.Module:
    """Build zoo model ``name`` from its YAML configuration.

    Args:
        name: a name from :func:`list_models`.
        compile: run the model's proto-object core through ``torch.compile`` (see
            :func:`~avsm_torch.models.compile.compile_model`; eager with one warning where no
            C++ compiler is present). The compiled model is not TorchScript-scriptable.
        **overrides: configuration keys of the model's YAML, dotted (``**{"pyramid.levels": 8}``)
            or nested (``pyramid={"levels": 8}``); an unknown key raises ``ValueError``.

    Returns:
        The model in eval mode, in the configured ``dtype``; a model whose YAML has a
        ``proposals:`` section carries its proposer keywords as ``model.proposal_options``
        (read by ``ProtoObjectProposer.for_model``).

    Example:
        >>> m = create_model("russell2014", dtype="float64")
    """
    cfg = get_config(name, **overrides)
    model = _REGISTRY[name](cfg)
    if "proposals" in cfg:
        model.proposal_options = proposal_options(cfg)
    dtype = cfg.get("dtype", "float32")
    if dtype not in _DTYPES:
        raise ValueError(f"dtype: expected one of {sorted(_DTYPES)}, got {dtype!r}")
    model = model.to(_DTYPES[dtype]).eval()
    if compile:
        from .compile import compile_model

        model = compile_model(model)
    return model
