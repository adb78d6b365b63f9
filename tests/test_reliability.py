"""Reliability: every case of the hostile-user review (issue 13), kept as a test.

- Output-folder safety: ``avsm run`` / ``avsm image`` replace or remove only files an earlier
  avsm run's manifest proves it wrote; the user's files survive byte for byte, whether the run
  succeeds, fails, is interrupted (SIGINT), terminated (SIGTERM) or killed (SIGKILL, cleaned by
  the next run); ``--out ""`` is refused; one run per folder (two real processes).
- No silent NaN: inputs beyond what the arithmetic takes and settings out of range are clear
  errors; non-finite maps are an error naming the channel.
- Settings validated by dotted key; half precision computed in float32 (CC against float32);
  ``.double()`` / ``.float()`` / ``.to(dtype)`` equal ``create_model(..., dtype=...)`` bit for bit.
- The small ones: truncated JPEG, RGBA, the peak of a 4-row image, unwritable ``--out``,
  complex audio, a folder as ``--array``.

The CLI cases run ``python -m avsm_torch.cli`` through ``subprocess``.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

import cv2
import numpy as np
import pytest
import soundfile as sf
import torch

import avsm_torch
from avsm_torch.io import VideoWriter
from avsm_torch.models.checks import checks_enabled
from avsm_torch.pipeline import PipelineError, UsageError, analyse_image, run_video
from avsm_torch.pipeline.lock import LOCK_NAME
from avsm_torch.pipeline.outdir import MANIFEST_NAME, STAGING_PREFIX
from avsm_torch.precision import fixed_buffers
from conftest import SHARED, shared_dir

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}


# ----------------------------------------------------------------------------- helpers
def _cli(*args, cwd=None, timeout=600):
    r = subprocess.run([sys.executable, "-m", "avsm_torch.cli", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, env=ENV, timeout=timeout)
    return r.returncode, r.stdout, r.stderr


def _start(*args, cwd=None):
    return subprocess.Popen([sys.executable, "-m", "avsm_torch.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=cwd, env=ENV)


def _snapshot(folder: Path) -> Dict[str, bytes]:
    """Every file below ``folder`` (relative name → bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _wait_for(cond, timeout=300.0, proc=None):
    t0 = time.monotonic()
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"process ended early: rc {proc.returncode}, {proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.05)


def _staged_files(out: Path) -> List[Path]:
    return [q for st in out.glob(STAGING_PREFIX + "*") for q in st.iterdir() if not q.name.startswith(".avsm")]


@pytest.fixture(scope="module")
def media(tmp_path_factory):
    """A 4-frame and a 30-frame 32x64 clip, a 30-frame 192x384 clip (a run that lasts several
    seconds on any machine: 32x64 frames ran at 13 frames/s on a fast one, so that run ended
    before a second process had even imported torch), first-order ambisonics, a NaN recording,
    an image."""
    d = tmp_path_factory.mktemp("media")
    rng = np.random.default_rng(3)
    for name, n, (h, w) in (("clip.mp4", 4, (32, 64)), ("long.mp4", 30, (32, 64)), ("busy.mp4", 30, (192, 384))):
        with VideoWriter(d / name, 10.0, (h, w)) as vw:
            for _ in range(n):
                vw.write(rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    sf.write(str(d / "foa.wav"), 0.1 * rng.standard_normal((4410 * 30, 4)).astype(np.float32), 44100, subtype="FLOAT")
    bad = 0.1 * rng.standard_normal((4410 * 4, 4)).astype(np.float32)
    bad[4410 * 2 + 7, 1] = np.nan  # the third frame's hop
    sf.write(str(d / "nan.wav"), bad, 44100, subtype="FLOAT")
    cv2.imwrite(str(d / "img.png"), rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    cv2.imwrite(str(d / "other.png"), rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    return d


def _user_files(out: Path) -> Dict[str, bytes]:
    out.mkdir(parents=True, exist_ok=True)
    mine = {"color.npy": b"my own colour study", "summary.json": b'{"mine": true}\n', "timeline.png": b"my plot",
            "notes.txt": b"keep me"}
    for k, v in mine.items():
        (out / k).write_bytes(v)
    return mine


# ------------------------------------------------------------- 1. the folder is the user's
def test_run_without_save_maps_keeps_the_users_color_npy(media, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "color.npy").write_bytes(b"my own colour study")
    rc, so, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out)
    assert rc == 0, se
    assert (out / "color.npy").read_bytes() == b"my own colour study"
    assert (out / "summary.json").is_file() and (out / MANIFEST_NAME).is_file()
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert "color.npy" not in manifest["files"] and "summary.json" in manifest["files"]


def test_users_file_under_an_output_name_is_an_error_before_any_work(media, tmp_path):
    out = tmp_path / "o"
    mine = _user_files(out)
    rc, so, se = _cli("run", media / "clip.mp4", "--audio", media / "nan.wav", "--out", out)
    assert rc == 1, se
    line = se.strip().splitlines()[-1]
    assert line.startswith("avsm run: error: --out:") and "'summary.json'" in line and "'timeline.png'" in line, se
    assert "did not write" in line
    assert "model" not in so  # stopped before the model was built
    assert _snapshot(out) == mine


def test_failed_run_leaves_an_earlier_run_and_the_users_files_byte_for_byte(media, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_bytes(b"keep me")
    rc, _, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out, "--save-maps")
    assert rc == 0, se
    before = _snapshot(out)
    rc, _, se = _cli("run", media / "clip.mp4", "--audio", media / "nan.wav", "--out", out, "--proposals")
    assert rc == 1 and "NaN" in se, se
    assert _snapshot(out) == before


def test_rerun_replaces_only_what_the_manifest_proves(media, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_bytes(b"keep me")
    assert _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out, "--save-maps")[0] == 0
    assert (out / "avsm1.npy").is_file()
    rc, _, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out)  # no --save-maps now
    assert rc == 0, se
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([MANIFEST_NAME, "notes.txt", "overlay.mp4", "panel.mp4", "summary.json", "timeline.png"])
    assert (out / "notes.txt").read_bytes() == b"keep me"
    # a listed file the user changed since is no longer avsm's: never replaced
    (out / "timeline.png").write_bytes(b"edited by hand")
    rc, _, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out)
    assert rc == 1 and "'timeline.png'" in se, se
    assert (out / "timeline.png").read_bytes() == b"edited by hand"


def test_empty_out_is_refused(media, tmp_path):
    mine = _user_files(tmp_path / "cwd")
    for cmd in (["run", media / "clip.mp4", "--audio", media / "foa.wav"], ["image", media / "img.png"]):
        rc, _, se = _cli(*cmd, "--out", "", cwd=tmp_path / "cwd")
        assert rc == 2 and "--out: expected a folder" in se, se
    with pytest.raises(UsageError, match="--out"):
        analyse_image(np.zeros((32, 32, 3), np.uint8), "")
    assert _snapshot(tmp_path / "cwd") == mine


# -------------------------------------------------------------- 2. one run per folder
def test_second_run_into_a_busy_folder_fails_at_once_naming_the_first(media, tmp_path):
    out = tmp_path / "o"
    a = _start("run", media / "busy.mp4", "--audio", media / "foa.wav", "--out", out, "--save-maps")
    _wait_for(lambda: (out / LOCK_NAME).exists(), proc=a)
    t0 = time.monotonic()
    rc, _, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out, "--save-maps")
    waited = time.monotonic() - t0
    assert rc == 1, se
    assert f"is in use by another avsm run (pid {a.pid}" in se and "busy.mp4" in se, se
    assert a.poll() is None, f"the first run ended before the second gave up ({waited:.1f} s)"
    so_a, se_a = a.communicate(timeout=600)
    assert a.returncode == 0, se_a
    s = json.loads((out / "summary.json").read_text())
    assert s["frames"] == 30 and s["video"]["path"].endswith("busy.mp4")
    assert np.load(out / "avsm1.npy").shape[0] == 30
    assert not (out / LOCK_NAME).exists() and not list(out.glob(STAGING_PREFIX + "*"))


def test_stale_lock_of_a_dead_process_is_taken_over(media, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "command": "avsm run old.mp4"}))
    rc, so, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out)
    assert rc == 0, se
    assert f"took over the lock of an avsm run that is no longer running (pid {dead.pid}" in se, se
    assert not (out / LOCK_NAME).exists()


# ------------------------------------------------------- 3. all or nothing for avsm image
def test_image_failing_part_way_leaves_the_earlier_run(media, tmp_path, monkeypatch):
    from avsm_torch.io import writers
    from avsm_torch.pipeline import read_image

    out = tmp_path / "o"
    analyse_image(read_image(media / "img.png"), out, input_label="img.png")
    (out / "notes.txt").write_bytes(b"keep me")
    before = _snapshot(out)
    real = writers.atomic_write_bytes

    def fail_on_overlay(path, data):
        if Path(path).name == "overlay.png":
            raise OSError(28, "No space left on device (simulated)")
        return real(path, data)

    monkeypatch.setattr(writers, "atomic_write_bytes", fail_on_overlay)
    with pytest.raises(OSError, match="simulated"):
        analyse_image(read_image(media / "other.png"), out, input_label="other.png")
    assert _snapshot(out) == before


def test_image_with_a_folder_in_the_way_fails_before_any_work(media, tmp_path):
    out = tmp_path / "o"
    (out / "overlay.png").mkdir(parents=True)
    (out / "overlay.png" / "keep.txt").write_bytes(b"mine")
    rc, so, se = _cli("image", media / "img.png", "--out", out)
    assert rc == 1 and "'overlay.png'" in se and "did not write" in se, se
    assert "model" not in so
    assert _snapshot(out) == {"overlay.png/keep.txt": b"mine"}


def test_commit_error_puts_everything_back(media, tmp_path, monkeypatch):
    import avsm_torch.pipeline.outdir as outdir
    from avsm_torch.pipeline import read_image

    out = tmp_path / "o"
    analyse_image(read_image(media / "img.png"), out, input_label="img.png")
    before = _snapshot(out)
    real, calls = os.replace, []

    def flaky(a, b):
        calls.append((a, b))
        if len(calls) == 12:  # 4 staged writes, the old manifest and 4 files aside, 2 new files in
            raise OSError(5, "I/O error (simulated)")
        return real(a, b)

    monkeypatch.setattr(outdir.os, "replace", flaky)
    with pytest.raises(OSError, match="simulated"):
        analyse_image(read_image(media / "other.png"), out, input_label="other.png")
    monkeypatch.setattr(outdir.os, "replace", real)
    assert _snapshot(out) == before


# -------------------------------------------------------------- 4. signals and kills
@pytest.mark.parametrize("sig, rc_expected", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_sigterm_and_sigint_leave_the_folder_as_it_was(media, tmp_path, sig, rc_expected):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_bytes(b"keep me")
    assert _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out)[0] == 0
    before = _snapshot(out)
    p = _start("run", media / "long.mp4", "--audio", media / "foa.wav", "--out", out, "--save-maps", "--proposals")
    _wait_for(lambda: len(_staged_files(out)) > 0, proc=p)  # the streamed outputs are open
    p.send_signal(sig)
    _, se = p.communicate(timeout=300)
    assert p.returncode == rc_expected, se
    assert "holds what it held before" in se
    assert _snapshot(out) == before  # no .partial file, no staging folder, no lock


def test_killed_run_is_cleaned_by_the_next(media, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_bytes(b"keep me")
    p = _start("run", media / "long.mp4", "--audio", media / "foa.wav", "--out", out, "--save-maps")
    _wait_for(lambda: len(_staged_files(out)) > 0, proc=p)
    p.kill()
    p.wait()
    assert list(out.glob(STAGING_PREFIX + "*")) and (out / LOCK_NAME).exists()  # what SIGKILL leaves
    rc, so, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--out", out)
    assert rc == 0, se
    assert "removed the leftovers of an interrupted avsm run" in se and "took over the lock" in se, se
    assert not list(out.glob(STAGING_PREFIX + "*")) and not (out / LOCK_NAME).exists()
    assert not [q for q in out.rglob("*") if ".partial" in q.name]
    assert (out / "notes.txt").read_bytes() == b"keep me"


def test_run_killed_during_its_commit_is_undone_by_the_next(media, tmp_path):
    out = tmp_path / "o"
    img = media / "img.png"
    assert _cli("image", img, "--out", out)[0] == 0
    before = _snapshot(out)
    die = ("import os, sys, avsm_torch.pipeline.outdir as o\n"
           "real = os.replace\nn = [0]\n"
           "def replace(a, b):\n    n[0] += 1\n    real(a, b)\n    if n[0] == 11:\n        os._exit(9)\n"
           "o.os.replace = replace\n"
           "from avsm_torch.cli import main\nsys.exit(main(['image', sys.argv[1], '--out', sys.argv[2]]))\n")
    r = subprocess.run([sys.executable, "-c", die, str(media / "other.png"), str(out)], capture_output=True, text=True,
                       env=ENV, timeout=600)
    assert r.returncode == 9, r.stderr
    assert _snapshot(out) != before  # half committed
    from avsm_torch.pipeline.outdir import OutputFolder

    with OutputFolder(out, ["saliency.npy"], "test", note=lambda m: None):
        pass
    assert _snapshot(out) == before


# ------------------------------------------------------------------- 5. no silent NaN
def test_frame_whose_span_overflows_is_refused():
    x = torch.rand(1, 3, 32, 48)
    x[0, 0, 0, 0], x[0, 1, 5, 5] = 3e38, -3e38
    with pytest.raises(ValueError, match=r"x: values from -3e\+38 to 3e\+38 span more than torch.float32"):
        avsm_torch.create_model("russell2014")(x)
    with pytest.raises(ValueError, match="frame: values from"):
        avsm_torch.create_model("avsm1")(x)
    ok = x.double()  # a float64 model takes that span
    assert torch.isfinite(avsm_torch.create_model("russell2014", dtype="float64")(ok).saliency).all()


@pytest.mark.parametrize("arg, value, words", [
    ("flow", 1e20, "flow: expected values with magnitude <= 1e+12 pixels"),
    ("motion_map", 1e20, "motion_map: expected values with magnitude <= 1e+12"),
    ("audio_map", 3e38, "audio_map: expected values with magnitude <= 1e+12"),
])
def test_inputs_beyond_the_arithmetic_are_refused(arg, value, words):
    m = avsm_torch.create_model("avsm1")
    x = torch.rand(1, 3, 32, 48)
    shape = {"flow": (1, 2, 32, 48), "motion_map": (1, 1, 32, 48), "audio_map": (1, 1, 64, 128)}[arg]
    with pytest.raises(ValueError, match=words.replace("+", r"\+")):
        m(x, **{arg: torch.full(shape, value)})


@pytest.mark.parametrize("key, value", [("edge.lambda", 0), ("bo.alpha", float("inf"))])
def test_settings_that_gave_all_nan_maps_are_refused(key, value):
    with pytest.raises(ValueError, match=rf"^{key}: expected a finite number"):
        avsm_torch.create_model("russell2014", **{key: value})


def test_non_finite_maps_are_an_error_naming_the_channel():
    from avsm_torch.models.russell import Russell2014

    m = Russell2014(bo_alpha=float("inf"))  # the constructor, past the configuration's checks
    with pytest.raises(ValueError, match="russell2014: the intensity conspicuity map came out NaN or inf"):
        m(torch.rand(1, 3, 32, 48))


def test_checks_are_skipped_while_tracing_and_scripting():
    assert checks_enabled()
    traced = torch.jit.trace(lambda t: t * float(checks_enabled()), torch.ones(2), check_trace=False)
    assert float(traced(torch.ones(2)).sum()) == 0.0
    m = avsm_torch.create_model("russell2014")
    s = torch.jit.script(m)
    x = torch.rand(1, 3, 32, 48)
    assert torch.equal(s(x).saliency, m(x).saliency)


# --------------------------------------------------------------- 7. settings by key
@pytest.mark.parametrize("model, overrides, message", [
    ("russell2014", {"edge.lambda": "abc"}, "edge.lambda: expected a finite number > 0, got 'abc' (str)"),
    ("russell2014", {"pyramid.levels": 8.7}, "pyramid.levels: expected an integer >= 1 and <= 64, got 8.7"),
    ("russell2014", {"pyramid.levels": 0}, "pyramid.levels: expected an integer >= 1 and <= 64, got 0"),
    ("russell2014", {"pyramid.levels": 7}, "merge.collapse_level: expected <= pyramid.levels = 7, got 8"),
    ("russell2014", {"orientations_deg": []}, "orientations_deg: expected a list of one or more values, got []"),
    ("russell2014", {"channels": "intensity"}, "channels: expected a list of one or more values, got 'intensity' (str)"),
    ("russell2014", {"channels": ["intensity", "motion"]}, "channels: item 1: expected one of ['intensity', 'color', "
                                                             "'orientation'], got 'motion'"),
    ("russell2014", {"norm.M": 0}, "norm.M: expected a finite number > 0, got 0"),
    ("russell2014", {"color.lum_mask_frac": float("nan")}, "color.lum_mask_frac: expected a finite number >= 0 and <= 1, got nan"),
    ("russell2014", {"resize.antialias": "false"}, "resize.antialias: expected true or false, got 'false' (str)"),
    ("avsm1", {"fusion.avsm1_weights": {"intensity": -1.0, "audio": 1.0}},
     "fusion.avsm1_weights: weight of 'intensity': expected a finite number >= 0, got -1.0 (weights are non-negative)"),
    ("avsm1", {"fusion": {"vsm_weights": {"intensity": 0.0}}}, "fusion.vsm_weights: expected at least one positive weight"),
    ("avsm1", {"audio.band_hz": [300, 30000]}, "audio.band_hz: expected [low, high] with low < high <= audio.fs / 2 = 22050 Hz"),
    ("avsm1", {"audio.max_order": 2.5}, "audio.max_order: expected an integer >= 1, got 2.5"),
])
def test_settings_errors_name_the_key(model, overrides, message):
    with pytest.raises((ValueError, TypeError)) as e:
        avsm_torch.create_model(model, **overrides)
    assert str(e.value).startswith(message), str(e.value)


def test_integers_stay_integers_and_dotted_equals_nested():
    m = avsm_torch.create_model("russell2014", **{"pyramid.levels": 9.0})
    assert m.core.pyramid.levels == 9 and isinstance(m.core.pyramid.levels, int)
    w = {"intensity": 0.5, "color": 0.5}
    dotted = avsm_torch.get_config("avsm1", **{"fusion.vsm_weights": w})
    nested = avsm_torch.get_config("avsm1", fusion={"vsm_weights": w})
    assert dotted == nested and dotted["fusion"]["vsm_weights"] == w  # the table is replaced as a whole
    one = avsm_torch.get_config("avsm1", **{"fusion.vsm_weights.color": 0.5})
    assert one["fusion"]["vsm_weights"] == {"intensity": 0.25, "color": 0.5, "orientation": 0.25, "motion": 0.25}


def test_fusion_maps_stay_in_the_unit_range():
    m = avsm_torch.create_model("avsm1", **{"fusion.avsm1_weights": {"intensity": 3.0, "audio": 0.0, "color": 1.0}})
    out = m(torch.rand(1, 3, 48, 64), next_frame=torch.rand(1, 3, 48, 64))
    for name in ("vsm", "avsm1", "avsm2", "avsm3"):
        t = getattr(out, name)
        assert float(t.min()) >= 0.0 and float(t.max()) <= 1.0 + 1e-6, name


# --------------------------------------------------------------- 6. honest half precision
def _reference_images() -> Dict[str, torch.Tensor]:
    from avsm_torch.synthetic.still_scene import make_demo_scene

    imgs = {"demo_scene": torch.from_numpy(make_demo_scene(128, 256, 0)).permute(2, 0, 1)[None]}
    root = SHARED / "reference" / "visual" / "inputs"
    for case in ("ref_test", "skimage_astronaut"):
        if (root / f"{case}.png").exists():
            bgr = cv2.imread(str(root / f"{case}.png"), cv2.IMREAD_COLOR)
            imgs[case] = torch.from_numpy(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)).permute(2, 0, 1)[None]
    return imgs


def _cc(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(np.corrcoef(a.double().flatten().numpy(), b.double().flatten().numpy())[0, 1])


# each half type once per model family (the two core models share the precision code): the
# CI budget is 20 minutes on 2 cores
@pytest.mark.parametrize(
    "name,dtype",
    [("russell2014", "float16"), ("avsm1", "bfloat16"), ("itti1998", "float16"), ("itti1998", "bfloat16")],
)
def test_half_precision_computes_in_float32(name, dtype):
    half = avsm_torch.create_model(name, dtype=dtype)
    ref = avsm_torch.create_model(name)
    tdt = getattr(torch, dtype)
    for case, x in _reference_images().items():
        xin = x if name != "itti1998" else x.to(tdt) / 255.0
        with torch.no_grad():
            got, want = half(xin).saliency, ref(x if name != "itti1998" else x.float() / 255.0).saliency
        assert got.dtype == tdt and torch.isfinite(got.float()).all()
        cc = _cc(got, want)
        print(f"\n[{dtype}] {name} {case}: CC {cc:.6f} against float32")
        assert cc >= 0.999, (case, cc)
    for mod in half.modules():  # the fixed weights stay float32
        for n in fixed_buffers(mod):
            assert getattr(mod, n).dtype == torch.float32, (name, n)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_full_precisions_compute_in_their_dtype(dtype):
    m = avsm_torch.create_model("russell2014", dtype=dtype)
    out = m(torch.rand(1, 3, 32, 48, dtype=getattr(torch, dtype)))
    assert out.saliency.dtype == getattr(torch, dtype)


# --------------------------------------------------------- 8. precision follows the module
def _photo() -> torch.Tensor:
    root = shared_dir("reference", "visual", "inputs")
    bgr = cv2.imread(str(root / "skimage_astronaut.png"), cv2.IMREAD_COLOR)
    return torch.from_numpy(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)).permute(2, 0, 1)[None]


def test_double_equals_float64_construction_on_a_photo():
    x = _photo()
    want = avsm_torch.create_model("russell2014", dtype="float64")(x).saliency
    peak = float(want.abs().max())
    for how, m in (("double", avsm_torch.create_model("russell2014").double()),
                   ("to", avsm_torch.create_model("russell2014").to(torch.float64))):
        got = m(x).saliency
        rel = float((got - want).abs().max()) / peak
        print(f"\n[precision] .{how}() vs dtype=float64: max |diff| / peak = {rel:.3g}")
        assert rel <= 1e-14 and torch.equal(got, want), how


@pytest.mark.parametrize("name", avsm_torch.list_models())
def test_dtype_changes_are_bit_identical_to_construction(name):
    x = torch.rand(1, 3, 48, 64, generator=torch.Generator().manual_seed(0))
    f64 = avsm_torch.create_model(name, dtype="float64")
    f32 = avsm_torch.create_model(name)
    for got, want, xx in ((avsm_torch.create_model(name).double(), f64, x.double()),
                          (avsm_torch.create_model(name, dtype="float16").double(), f64, x.double()),
                          (avsm_torch.create_model(name, dtype="float64").float(), f32, x)):
        assert torch.equal(got(xx).saliency, want(xx).saliency), name
    for mod in f32.modules():  # every floating buffer has its float64 master
        masters = fixed_buffers(mod)
        for n, b in mod.named_buffers(recurse=False):
            if b.is_floating_point() and n != "_dtype_probe":
                assert n in masters and masters[n].dtype == torch.float64, (name, type(mod).__name__, n)


# --------------------------------------------------------------------- 9. the small ones
def test_truncated_jpeg_is_an_error(tmp_path):
    img = np.random.default_rng(0).integers(0, 255, (64, 80, 3), dtype=np.uint8)
    data = cv2.imencode(".jpg", img)[1].tobytes()
    (tmp_path / "cut.jpg").write_bytes(data[: len(data) // 2])
    rc, _, se = _cli("image", tmp_path / "cut.jpg", "--out", tmp_path / "o")
    assert rc == 1 and "PATH:" in se and "is truncated" in se, se
    assert not (tmp_path / "o").exists()


def test_rgba_is_composited_on_black_with_a_warning(tmp_path):
    rng = np.random.default_rng(0)
    bgra = rng.integers(0, 255, (48, 64, 4), dtype=np.uint8)
    bgra[:, :32, 3] = 0  # the left half hidden
    bgra[:, 32:, 3] = 255
    cv2.imwrite(str(tmp_path / "a.png"), bgra)
    rc, _, se = _cli("image", tmp_path / "a.png", "--out", tmp_path / "o")
    assert rc == 0, se
    assert "warning: PATH: 'a.png' has transparent pixels; the image is composited on black" in se, se
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert any("composited on black" in w for w in s["warnings"])
    from avsm_torch.pipeline import read_image

    rgb = read_image(tmp_path / "a.png", warn=lambda m: None)
    assert not rgb[:, :32].any()
    assert np.array_equal(rgb[:, 32:], cv2.cvtColor(bgra[:, 32:, :3], cv2.COLOR_BGR2RGB))


def test_peak_is_reported_inside_a_4_row_image(tmp_path):
    img = np.random.default_rng(0).integers(0, 255, (4, 3840, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "strip.png"), img)
    rc, _, se = _cli("image", tmp_path / "strip.png", "--out", tmp_path / "o")
    assert rc == 0, se
    peak = json.loads((tmp_path / "o" / "summary.json").read_text())["peak"]
    assert 0.0 <= peak["y"] <= 3.0 and 0.0 <= peak["x"] <= 3839.0, peak


def test_unwritable_out_fails_before_the_model(media, tmp_path):
    (tmp_path / "file").write_text("a file, not a folder")
    for cmd in (["image", media / "img.png"], ["run", media / "clip.mp4", "--audio", media / "foa.wav"]):
        rc, so, se = _cli(*cmd, "--out", tmp_path / "file" / "sub")
        assert rc == 1 and "--out: cannot create the folder" in se and "Traceback" not in se, se
        assert "model" not in so


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_fails_before_the_model(media, tmp_path):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        rc, so, se = _cli("image", media / "img.png", "--out", out)
    finally:
        out.chmod(0o755)
    assert rc == 1 and "--out: cannot write into the folder" in se and "model" not in so, se


def test_complex_audio_is_refused():
    m = avsm_torch.create_model("avsm1")
    sh = torch.randn(1, 4, 4410, dtype=torch.complex64)
    with pytest.raises(TypeError, match="audio: expected a real .* got dtype torch.complex64"):
        m(torch.rand(1, 3, 32, 48), audio=sh)


def test_folder_as_array_gets_its_own_message(media, tmp_path):
    (tmp_path / "layouts").mkdir()
    rc, _, se = _cli("run", media / "clip.mp4", "--audio", media / "foa.wav", "--audio-format", "mics",
                     "--array", tmp_path / "layouts", "--out", tmp_path / "o")
    assert rc == 1 and "--array:" in se and "is a folder" in se and "no such layout file" not in se, se
