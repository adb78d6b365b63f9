"""The API reference: every docstring Example runs (doctest), the public names are documented,
and the mkdocs site builds with warnings as errors where the ``docs`` extra is installed."""
from __future__ import annotations

import doctest
import importlib
import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import avsm_torch
import avsm_torch.viz

ROOT = Path(__file__).resolve().parents[1]

#: Modules whose docstring examples run here (every module the API reference shows, and more).
DOCTEST_MODULES = [
    "avsm_torch",
    "avsm_torch.models.registry",
    "avsm_torch.models.russell",
    "avsm_torch.models.avsm",
    "avsm_torch.models.stream",
    "avsm_torch.models.fusion",
    "avsm_torch.models.export",
    "avsm_torch.models.batching",
    "avsm_torch.models.configured",
    "avsm_torch.itti.model",
    "avsm_torch.ops.tracing",
    "avsm_torch.ops.dft",
    "avsm_torch.ops.normalization",
    "avsm_torch.ops.resize",
    "avsm_torch.proto.core",
    "avsm_torch.proto.features",
    "avsm_torch.viz",
]


@pytest.mark.parametrize("module", DOCTEST_MODULES)
def test_docstring_examples_run(module):
    torch.manual_seed(0)
    mod = importlib.import_module(module)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(mod, module) if t.examples]
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {module}"


def _public():
    out = [(n, getattr(avsm_torch, n)) for n in avsm_torch.__all__]
    out += [("viz." + n, getattr(avsm_torch.viz, n)) for n in avsm_torch.viz.__all__ if callable(getattr(avsm_torch.viz, n))]
    return [(n, o) for n, o in out if inspect.isclass(o) or inspect.isfunction(o)]


@pytest.mark.parametrize("name,obj", _public(), ids=[n for n, _ in _public()])
def test_public_names_have_examples_and_sections(name, obj):
    doc = inspect.getdoc(obj) or ""
    assert "Examples:" in doc and ">>>" in doc, f"{name}: no runnable Examples section"
    params = [p for p in inspect.signature(obj).parameters if p not in ("self", "args", "kwargs")]
    if params:
        assert "Args:" in doc or "Attributes:" in doc, f"{name}: no Args section"
    if inspect.isclass(obj) and issubclass(obj, torch.nn.Module):
        assert "Shape:" in doc, f"{name}: no Shape section"
    if inspect.isfunction(obj):
        assert "Returns:" in doc, f"{name}: no Returns section"


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings_handlers") is None,
                    reason="the docs extra (mkdocs, mkdocstrings[python]) is not installed")
def test_api_reference_builds_strict(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "build_docs.py"), "--out", str(tmp_path / "site")],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "site" / "api" / "models" / "index.html").is_file()
