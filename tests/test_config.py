"""Every key of every zoo YAML has one destination, and reaches it under the table's name.

The tables of :mod:`avsm_torch.models.config` say where each key goes; these tests check them
against the YAML files (no key without a destination, no row without a key), against the
constructors (every row names a real keyword and its value arrives there), and that unknown and
(fixed) keys are refused with a message naming the key.
"""
from __future__ import annotations

import inspect

import pytest
import torch

import avsm_torch
from avsm_torch.itti import Itti1998
from avsm_torch.models import AVSMNet, AVSMStream, Russell2014
from avsm_torch.models.config import (
    AVSM_ARGS,
    DERIVED,
    FIXED,
    META,
    PROPOSAL_ARGS,
    RUSSELL_ARGS,
    config_dir,
    flatten,
    lookup,
)
from avsm_torch.proposals import ProtoObjectProposer
from avsm_torch.proto.core import ProtoObjectCore

TABLES = {"russell2014": (Russell2014, RUSSELL_ARGS), "itti1998": None}
TABLES.update({n: (AVSMNet, AVSM_ARGS) for n in ("vsm", "asm", "avsm1", "avsm2", "avsm3")})
DERIVED_KEYS = {k for keys, _ in DERIVED.values() for k in keys}


def _keywords(fn) -> set:
    return {p.name for p in inspect.signature(fn).parameters.values() if p.kind is not p.VAR_KEYWORD}


def test_every_zoo_model_has_a_table():
    assert sorted(TABLES) == avsm_torch.list_models()
    assert sorted(p.stem for p in config_dir().glob("*.yaml")) == avsm_torch.list_models()


@pytest.mark.parametrize("name", sorted(TABLES))
def test_every_key_has_one_destination(name):
    flat = flatten(avsm_torch.get_config(name))
    if TABLES[name] is None:  # itti1998: the keys are Itti1998's keywords (build_itti1998 passes them on)
        assert set(flat) - set(META) <= _keywords(Itti1998.__init__)
        return
    rows = [a.key for a in TABLES[name][1] + PROPOSAL_ARGS]
    assert len(rows) == len(set(rows)), "a key listed twice"
    for key in flat:
        owners = [r for r in rows if key == r or key.startswith(r + ".")]  # dict-valued rows own their entries
        others = (key in FIXED) + (key in META) + (key in DERIVED_KEYS)
        assert len(owners) + others == 1, f"{key}: expected one destination, got rows {owners} and {others} other(s)"
    for r in rows:
        lookup(avsm_torch.get_config(name), r)  # no row without its key


@pytest.mark.parametrize("name", ["russell2014", "avsm1"])
def test_table_names_are_constructor_keywords(name):
    cls, table = TABLES[name]
    accepted = _keywords(cls.__init__) | _keywords(ProtoObjectCore.__init__)
    names = [a.name for a in table if a.name is not None] + list(DERIVED)
    assert len(names) == len(set(names))
    assert set(names) <= accepted, sorted(set(names) - accepted)


def test_proposal_keys_are_proposer_keywords_and_reach_it():
    names = [a.name for a in PROPOSAL_ARGS]
    assert len(names) == len(set(names)) and set(names) <= _keywords(ProtoObjectProposer.__init__)
    m = avsm_torch.create_model("avsm1", **{"proposals.tight_frac": 0.3, "proposals.threshold_range": [0.1, 0.4]})
    p = ProtoObjectProposer.for_model(m, max_proposals=7)
    assert p.tight_frac == 0.3 and p.threshold_range == [0.1, 0.4] and p.max_proposals == 7
    cfg = avsm_torch.get_config("russell2014")
    q = ProtoObjectProposer.for_model(avsm_torch.create_model("russell2014"))
    for a in PROPOSAL_ARGS:
        v = getattr(q, a.name)
        assert (list(v) if isinstance(v, (list, tuple)) else v) == (list(a.cast(lookup(cfg, a.key))) if isinstance(a.cast(lookup(cfg, a.key)), tuple) else a.cast(lookup(cfg, a.key))), a.key
    # the YAML's values are the class defaults (one source of the tuned values)
    defaults = {k: v.default for k, v in inspect.signature(ProtoObjectProposer.__init__).parameters.items()}
    for a in PROPOSAL_ARGS:
        d = defaults[a.name]
        d = list(d) if isinstance(d, tuple) else d
        y = a.cast(lookup(cfg, a.key))
        assert d == (list(y) if isinstance(y, tuple) else y), a.key


@pytest.mark.parametrize("name", sorted(n for n in TABLES if TABLES[n] is not None))
def test_every_key_reaches_its_constructor(name, monkeypatch):
    cls, table = TABLES[name]
    seen = {}

    def spy(target):
        original = target.__init__

        def init(self, *args, **kwargs):
            seen.setdefault(target.__name__, kwargs)
            original(self, *args, **kwargs)

        monkeypatch.setattr(target, "__init__", init)

    spy(cls)
    spy(ProtoObjectCore)
    avsm_torch.create_model(name)
    cfg = avsm_torch.get_config(name)
    core_keywords = _keywords(ProtoObjectCore.__init__)
    for a in table:
        if a.name is None:
            continue
        where = "ProtoObjectCore" if a.name in core_keywords else cls.__name__
        assert seen[where][a.name] == a.cast(lookup(cfg, a.key)), a.key
    for arg, (_, derive) in DERIVED.items():
        assert seen["ProtoObjectCore"][arg] == derive(cfg)


def test_values_reach_the_stages():
    m = avsm_torch.create_model(
        "avsm1", resize={"antialias": False}, cs={"zero_cross_radius": 3}, pyramid={"mode": "full"},
        **{"motion.last_frame": "zero", "audio.yaw": 0.5},
    )
    assert m.core.pyramid.resize.antialias is False
    assert m.core.r0 == 3.0 and m.core.bo.pad == 9  # R0 from the DoG, once, for BO and grouping
    assert m.core.grouping.pad == 9
    assert m.core.pyramid.factor == 0.5
    assert m.yaw == 0.5 and m.last_frame == "zero" and AVSMStream(m).last_frame == "zero"
    assert AVSMStream(m, last_frame="reuse").last_frame == "reuse"
    p = ProtoObjectProposer.for_model(m, max_proposals=5)
    assert (p.r0, p.factor, p.collapse_level, p.max_proposals) == (3.0, 0.5, 8, 5)
    itti = avsm_torch.create_model("itti1998", num_iter=2)
    assert itti.iterative.num_iter == 2


@pytest.mark.parametrize("name", sorted(TABLES))
@pytest.mark.parametrize("key", ["no_such_key", "cs.no_such_key", "audio.nope"])
def test_unknown_key_raises_naming_it(name, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        avsm_torch.create_model(name, **{key: 1})
    section, _, leaf = key.partition(".")
    if leaf:  # the nested spelling
        with pytest.raises(ValueError, match=key.replace(".", r"\.")):
            avsm_torch.create_model(name, **{section: {leaf: 1}})


@pytest.mark.parametrize("key", sorted(FIXED))
def test_fixed_keys_are_validated(key):
    name = "avsm1" if key.startswith("audio.") else "russell2014"
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        avsm_torch.create_model(name, **{key: "something else"})
    avsm_torch.create_model(name, **{key: FIXED[key]})  # the implemented value is accepted


@pytest.mark.parametrize(
    "name, key, value",
    [
        ("russell2014", "fusion.mode", "seed"),
        ("avsm1", "fusion.mode", "reference"),
        ("avsm1", "motion.last_frame", "again"),
        ("russell2014", "pyramid.mode", "third"),
        ("avsm1", "fusion.reference_weight", 0.5),
    ],
)
def test_bad_choices_raise_naming_the_key(name, key, value):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        avsm_torch.create_model(name, **{key: value})


def test_dotted_and_nested_overrides_agree():
    a = avsm_torch.create_model("russell2014", **{"bo.alpha": 2, "pyramid.levels": 9})
    b = avsm_torch.create_model("russell2014", bo={"alpha": 2}, pyramid={"levels": 9})
    assert a.core.bo.alpha == b.core.bo.alpha == 2.0 and a.core.pyramid.levels == b.core.pyramid.levels == 9
    x = torch.rand(1, 3, 40, 48)
    assert torch.equal(a(x).saliency, b(x).saliency)
