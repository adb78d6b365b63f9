"""The configuration a zoo model was built from, carried by the model and by its ``state_dict``.

Every weight of the zoo is a fixed, non-persistent buffer computed from the configuration, so the
configuration *is* the checkpoint: :class:`ConfiguredModel` stores it as the module's extra state
(``state_dict()["_extra_state"]``) and :meth:`~ConfiguredModel.set_extra_state` refuses a
checkpoint whose configuration differs from the model's, naming the keys that differ.
"""
from __future__ import annotations

import copy
from typing import Any, Dict, List, Mapping, Optional, Sequence

import torch
from torch import nn

from .config import flatten

__all__ = ["ConfiguredModel", "plain_config", "config_differences"]


def plain_config(cfg: Any) -> Any:
    """A configuration as plain YAML-like data: tuples become lists, mappings plain dicts (a copy)."""
    if isinstance(cfg, Mapping):
        return {str(k): plain_config(v) for k, v in cfg.items()}
    if isinstance(cfg, (list, tuple)):
        return [plain_config(v) for v in cfg]
    return copy.deepcopy(cfg)


def config_differences(ours: Mapping[str, Any], theirs: Mapping[str, Any]) -> List[str]:
    """``"key: checkpoint X, model Y"`` for every dotted key whose values differ (or exist on one side only)."""
    a, b = flatten(plain_config(ours)), flatten(plain_config(theirs))
    out: List[str] = []
    for k in sorted(set(a) | set(b)):
        if k == "description":
            continue
        va, vb = a.get(k, "<absent>"), b.get(k, "<absent>")
        if va != vb:
            out.append(f"{k}: checkpoint {vb!r}, model {va!r}")
    return out


class ConfiguredModel(nn.Module):
    """Base of the zoo's models: ``config``, a checkpoint that carries it, and a short ``repr``.

    ``config`` is the resolved configuration (:func:`~avsm_torch.get_config` plus the overrides)
    that :func:`~avsm_torch.create_model` built the model from, or None for a model built from its
    class directly. ``avsm_torch.create_model(**model.config)`` builds the same model again.
    """

    #: Configuration keys shown by ``repr(model)`` (subclasses name their key settings).
    repr_keys: Sequence[str] = ("name",)

    def __init__(self) -> None:
        super().__init__()
        self.config = None  # Optional[Dict[str, Any]]; set by create_model

    @torch.jit.unused
    def get_extra_state(self) -> Dict[str, Any]:
        """``{"config": model.config}``: what ``state_dict()`` records under ``_extra_state``."""
        return {"config": plain_config(self.config) if self.config is not None else None}

    @torch.jit.unused
    def set_extra_state(self, state: Any) -> None:
        """Check a checkpoint's configuration against the model's (``load_state_dict``).

        Raises:
            ValueError: naming every key whose value differs, when both configurations are known.
        """
        if not isinstance(state, Mapping) or "config" not in state:
            raise ValueError(f"state_dict: expected an '_extra_state' {{'config': ...}} from avsm_torch, got {state!r:.200}")
        theirs = state["config"]
        if theirs is None or self.config is None:
            return  # a model built from its class records no configuration: nothing to compare
        diff = config_differences(self.config, theirs)
        if diff:
            name = theirs.get("name", "?")
            raise ValueError(
                f"state_dict: the checkpoint was made by a model of another configuration ({len(diff)} key(s) differ: "
                + "; ".join(diff)
                + f"). Build the matching model with avsm_torch.create_model(**config), config = the checkpoint's "
                f"'_extra_state'['config'] (model {name!r})"
            )

    def extra_repr(self) -> str:
        if self.config is None:
            return ""
        flat = flatten(self.config)
        parts = [f"{k.split('.')[-1] if k != 'name' else 'name'}={flat[k]!r}" for k in self.repr_keys if k in flat]
        return ", ".join(parts)
