"""The model zoo: ``register_model``, ``create_model`` and ``list_models`` (timm-style)."""
from __future__ import annotations

import fnmatch
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import torch
from torch import nn

from .config import Arg, arguments, load_config, merge_overrides, proposal_options
from .configured import plain_config

__all__ = ["register_model", "create_model", "list_models", "get_config", "is_model", "model_entrypoint"]

Builder = Callable[[Dict[str, Any]], nn.Module]
_REGISTRY: Dict[str, Builder] = {}
_TABLES: Dict[str, Sequence[Arg]] = {}
_DTYPES = {"float32": torch.float32, "float64": torch.float64, "float16": torch.float16, "bfloat16": torch.bfloat16}


def register_model(name: str, args: Optional[Sequence[Arg]] = None) -> Callable[[Builder], Builder]:
    """Decorator registering ``builder(cfg) -> nn.Module`` under ``name``.

    The model's configuration is the YAML file ``configs/<name>.yaml`` of the package.

    Args:
        name: the model's name (unique).
        args: the model's key table (:mod:`avsm_torch.models.config`); :func:`get_config`
            validates every configuration with it.

    Returns:
        The decorator; it returns the builder unchanged.

    Examples:
        >>> register_model("russell2014")(lambda cfg: None)
        Traceback (most recent call last):
        ...
        ValueError: name: model 'russell2014' is already registered
    """

    def deco(fn: Builder) -> Builder:
        if name in _REGISTRY:
            raise ValueError(f"name: model {name!r} is already registered")
        _REGISTRY[name] = fn
        if args is not None:
            _TABLES[name] = tuple(args)
        return fn

    return deco


def list_models(
    filter: Union[str, Sequence[str]] = "",
    module: str = "",
    pretrained: bool = False,
    exclude_filters: Union[str, Sequence[str]] = "",
    name_matches_cfg: bool = False,
    include_tags: Optional[bool] = None,
) -> List[str]:
    """Registered model names, sorted, as ``timm.list_models`` gives them.

    Args:
        filter: a shell-style pattern (``"avsm*"``) or a list of them (a name matching any is kept);
            empty: every model.
        module: accepted for timm compatibility; every model belongs to ``avsm_torch``.
        pretrained: only models with pretrained weights; every zoo model qualifies (its weights
            are fixed and built from the configuration: nothing is downloaded).
        exclude_filters: pattern(s) whose matches are removed.
        name_matches_cfg, include_tags: accepted for timm compatibility (no tags here).

    Returns:
        The matching names, sorted.

    Examples:
        >>> list_models("avsm*")
        ['avsm1', 'avsm2', 'avsm3']
        >>> list_models(["itti*", "russell*"], pretrained=True)
        ['itti1998', 'russell2014']
    """
    names = sorted(_REGISTRY)
    include = _patterns(filter, "filter")
    if include:
        names = [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in include)]
    exclude = _patterns(exclude_filters, "exclude_filters")
    if exclude:
        names = [n for n in names if not any(fnmatch.fnmatchcase(n, p) for p in exclude)]
    return names


def _patterns(value: Union[str, Sequence[str]], name: str) -> List[str]:
    if isinstance(value, str):
        return [value] if value else []
    if isinstance(value, (list, tuple, set)) and all(isinstance(p, str) for p in value):
        return [p for p in value if p]
    raise TypeError(f"{name}: expected a pattern string or a list of them, got {value!r}")


def is_model(name: str) -> bool:
    """True if ``name`` is a registered model (timm's ``is_model``).

    Args:
        name: a model name.

    Returns:
        Whether :func:`create_model` knows it.

    Examples:
        >>> is_model("russell2014"), is_model("resnet50")
        (True, False)
    """
    return name in _REGISTRY


def model_entrypoint(name: str) -> Builder:
    """The builder registered under ``name`` (timm's ``model_entrypoint``).

    Args:
        name: a name from :func:`list_models`.

    Returns:
        ``builder(cfg) -> nn.Module``, cfg as :func:`get_config` gives it (no dtype cast, no
        ``model.config``: :func:`create_model` adds those).

    Examples:
        >>> model_entrypoint("russell2014").__name__
        'build_russell2014'
    """
    if name not in _REGISTRY:
        raise ValueError(f"name: unknown model {name!r}; available: {list_models()}")
    return _REGISTRY[name]


def get_config(name: str, **overrides: Any) -> Dict[str, Any]:
    """The model's configuration (its YAML) with ``overrides`` applied and validated.

    Args:
        name: a name from :func:`list_models`.
        **overrides: keys of the YAML, dotted or nested.

    Returns:
        The resolved configuration, a nested dict (what ``model.config`` holds).

    Examples:
        >>> get_config("russell2014", **{"pyramid.levels": 9})["pyramid"]["levels"]
        9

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


def create_model(
    name: str,
    pretrained: bool = False,
    compile: bool = False,
    pretrained_cfg: Any = None,
    pretrained_cfg_overlay: Any = None,
    checkpoint_path: str = "",
    **overrides: Any,
) -> nn.Module:
    """Build zoo model ``name`` from its YAML configuration (timm-compatible signature).

    Args:
        name: a name from :func:`list_models`.
        pretrained: accepted for timm compatibility, True or False alike: the zoo's weights are
            fixed and computed from the configuration, so there is nothing to download.
        compile: run the model's proto-object core through ``torch.compile`` (see
            :func:`~avsm_torch.models.compile.compile_model`; eager with one warning where no
            C++ compiler is present). The compiled model is not TorchScript-scriptable.
        pretrained_cfg, pretrained_cfg_overlay: accepted for timm compatibility; must be None.
        checkpoint_path: a file saved with ``torch.save(model.state_dict(), path)``, loaded into the
            model (its configuration must match; see :class:`~avsm_torch.models.configured.ConfiguredModel`).
        **overrides: configuration keys of the model's YAML, dotted (``**{"pyramid.levels": 8}``)
            or nested (``pyramid={"levels": 8}``); an unknown key raises ``ValueError``. The keys of
            ``model.config`` are such keys, so ``create_model(**model.config)`` builds the same model.

    Returns:
        The model in eval mode, in the configured ``dtype``; a model whose YAML has a
        ``proposals:`` section carries its proposer keywords as ``model.proposal_options``
        (read by ``ProtoObjectProposer.for_model``). ``model.config`` is set.

    Examples:
        >>> m = create_model("russell2014", pretrained=False, dtype="float64")
        >>> m2 = create_model(**m.config)
        >>> m2.config == m.config
        True
    """
    if not isinstance(pretrained, bool):
        raise TypeError(f"pretrained: expected True or False, got {pretrained!r}")
    for key, value in (("pretrained_cfg", pretrained_cfg), ("pretrained_cfg_overlay", pretrained_cfg_overlay)):
        if value is not None:
            raise ValueError(f"{key}: expected None (the zoo has no pretrained configurations to choose from), got {value!r}")
    if "name" in overrides and overrides["name"] != name:
        raise ValueError(f"name: the overrides name model {overrides['name']!r}, but {name!r} was asked for")
    cfg = get_config(name, **overrides)
    model = _REGISTRY[name](cfg)
    if "proposals" in cfg:
        model.proposal_options = proposal_options(cfg)
    dtype = cfg.get("dtype", "float32")
    if dtype not in _DTYPES:
        raise ValueError(f"dtype: expected one of {sorted(_DTYPES)}, got {dtype!r}")
    model = model.to(_DTYPES[dtype]).eval()
    if hasattr(model, "config"):
        model.config = plain_config(cfg)
    if checkpoint_path:
        model.load_state_dict(torch.load(checkpoint_path, map_location="cpu", weights_only=True))
    if compile:
        from .compile import compile_model

        model = compile_model(model)
    return model
