"""The ``avsm`` command line: image, models, demo, errors, and the installed entry points.

The commands run in-process through ``avsm_torch.cli.main`` (no interpreter start-up), except
two real subprocess calls: the installed ``avsm`` script and ``python -m avsm_torch.cli``.
Images are small (96×128, demo 96×192) to keep the file's budget.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import avsm_torch
from avsm_torch.cli import main
from avsm_torch.synthetic.still_scene import OBJECTS, make_demo_scene
from avsm_torch.io import read_frame_rgb

H, W = 96, 128
DISK = (40.0, 34.0)  # (x, y) centre of the salient disk in the test image, input pixels
DISK_R = 7
CYAN = np.array([0, 255, 255], np.uint8)  # viz.CONTOUR_COLOR


def _write_png(path: Path, rgb: np.ndarray) -> Path:
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return path


def _test_image() -> np.ndarray:
    """Grey, lightly textured background with one saturated red disk at DISK."""
    rng = np.random.default_rng(1)
    img = (100 + rng.integers(-6, 7, (H, W, 3))).astype(np.uint8)
    yy, xx = np.mgrid[0:H, 0:W]
    img[np.hypot(xx - DISK[0], yy - DISK[1]) < DISK_R] = (230, 60, 40)
    return img


def _run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def image_run(tmp_path_factory):
    """``avsm image`` once on a generated PNG; (png, out_dir, rc, stdout, stderr).

    Module-scoped (capsys is not), so the output is captured by redirection.
    """
    d = tmp_path_factory.mktemp("cli_image")
    png = _write_png(d / "disk.png", _test_image())
    out_dir = d / "result"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(["image", str(png), "--out", str(out_dir)])
    return png, out_dir, rc, so.getvalue(), se.getvalue()


def test_models_lists_the_zoo(capsys):
    rc, out, err = _run(capsys, ["models"])
    assert rc == 0, err
    lines = {ln.split()[0]: ln for ln in out.splitlines() if ln.strip()}
    assert set(lines) == set(avsm_torch.list_models())
    desc = avsm_torch.get_config("russell2014")["description"]
    assert "russell2014" in lines and desc in lines["russell2014"]
    print(out)


def test_image_writes_all_files(image_run):
    png, out_dir, rc, out, err = image_run
    assert rc == 0, err
    for name in ("saliency.npy", "heatmap.png", "overlay.png", "summary.json"):
        assert (out_dir / name).is_file(), name
    assert not list(out_dir.glob(".*partial*")), "temporary files were left behind"
    assert str(out_dir) in out
    assert "upsampled" in out  # the printout says where the contour was traced
    print(out)


def test_image_saliency_equals_the_model(image_run):
    png, out_dir, rc, _, err = image_run
    assert rc == 0, err
    sal = np.load(out_dir / "saliency.npy")
    m = avsm_torch.create_model("russell2014")
    x = torch.from_numpy(read_frame_rgb(png)).permute(2, 0, 1)[None]
    with torch.inference_mode():
        ref = m(x).saliency[0, 0].numpy()
    assert sal.dtype == np.float32 and sal.ndim == 2
    assert sal.shape == ref.shape, (sal.shape, ref.shape)
    np.testing.assert_allclose(sal, ref, rtol=0, atol=1e-6 * float(np.abs(ref).max()))
    print(f"saliency.npy {sal.shape} float32, max {sal.max():.4g}, equal to the model's output")


def test_image_pngs_at_input_size_and_salient_where_the_disk_is(image_run):
    png, out_dir, rc, _, err = image_run
    assert rc == 0, err
    sal = np.load(out_dir / "saliency.npy")
    h, w = sal.shape
    cell = max(H / h, W / w)
    heat = read_frame_rgb(out_dir / "heatmap.png")
    over = read_frame_rgb(out_dir / "overlay.png")
    assert heat.shape == (H, W, 3) and over.shape == (H, W, 3)
    # the heat map's brightest pixel (inferno rises in brightness) lies on the disk
    yb, xb = np.unravel_index(int(np.argmax(heat.astype(int).sum(axis=2))), (H, W))
    assert np.hypot(xb - DISK[0], yb - DISK[1]) <= DISK_R + cell, (xb, yb)
    # the overlay holds a contour (cyan) around the disk, and nowhere far from it
    cy_, cx_ = np.nonzero(np.all(over == CYAN, axis=2))
    assert cx_.size > 0, "no 0.75 isocontour drawn"
    assert np.hypot(cx_ - DISK[0], cy_ - DISK[1]).max() <= DISK_R + 2 * cell
    assert cx_.min() < DISK[0] < cx_.max() and cy_.min() < DISK[1] < cy_.max()  # it encloses the centre
    print(f"heat-map peak at ({xb}, {yb}), contour box x {cx_.min()}..{cx_.max()}, y {cy_.min()}..{cy_.max()}; "
          f"disk at {DISK} r {DISK_R}; level-8 cell {cell:.1f} px")


def test_image_summary(image_run):
    png, out_dir, rc, _, err = image_run
    assert rc == 0, err
    s = json.loads((out_dir / "summary.json").read_text())
    sal = np.load(out_dir / "saliency.npy")
    h, w = sal.shape
    assert s["input"] == str(png) and s["size"] == [H, W] and s["model"] == "russell2014"
    assert s["map_shape"] == [h, w] and s["map_level"] == 8 and s["dtype"] == "float32"
    pk = s["peak"]
    assert pk["value"] == pytest.approx(float(sal.max()), rel=1e-6)
    assert sal[pk["map_row"], pk["map_col"]] == sal.max()
    # the peak cell's centre on the input, with the pyramid's geometry (level 8: 0.7071^-7 input
    # pixels per cell), lies within 1.5 cells of the disk: a 7-px disk is grouped at fine levels,
    # whose size-form merge into level 8 pulls it up to a cell towards the origin on this small frame
    cell = 0.7071**-7
    assert pk["x"] == pytest.approx((pk["map_col"] + 0.5) * cell - 0.5, abs=0.01)
    assert pk["y"] == pytest.approx((pk["map_row"] + 0.5) * cell - 0.5, abs=0.01)
    assert abs(pk["x"] - DISK[0]) <= 1.5 * cell and abs(pk["y"] - DISK[1]) <= 1.5 * cell, pk
    assert s["contour"]["level"] == 0.75 and s["contour"]["count"] >= 1
    for k in ("read_s", "build_model_s", "model_s", "write_outputs_s", "total_s"):
        assert s["timings"][k] >= 0.0
    assert set(s["files"]) >= {"saliency.npy", "heatmap.png", "overlay.png", "summary.json"}
    print(f"summary peak {pk}, timings {s['timings']}")


def test_demo_scene_generator():
    a = make_demo_scene(96, 192, seed=3)
    assert a.shape == (96, 192, 3) and a.dtype == np.uint8
    assert np.array_equal(a, make_demo_scene(96, 192, seed=3))
    assert not np.array_equal(a, make_demo_scene(96, 192, seed=4))  # the texture follows the seed
    px = {k: a[int(fy * 96), int(fx * 192)].astype(int) for k, (fx, fy) in OBJECTS.items()}
    assert px["bright_disk"].min() > 220  # near white
    r, g, b = px["colour_popout"]
    assert r > 180 and g < 60 and b < 60  # saturated red
    assert px["oriented_bar"].max() < 60  # dark
    with pytest.raises(ValueError, match="height"):
        make_demo_scene(8, 192)
    with pytest.raises(TypeError, match="seed"):
        make_demo_scene(96, 192, seed=1.5)


def test_demo_writes_its_files(tmp_path, capsys):
    out_dir = tmp_path / "demo"
    rc, out, err = _run(capsys, ["demo", "--image", "--out", out_dir, "--size", "96x192"])
    assert rc == 0, err
    for name in ("scene.png", "saliency.npy", "heatmap.png", "overlay.png", "summary.json"):
        assert (out_dir / name).is_file(), name
    scene = read_frame_rgb(out_dir / "scene.png")
    assert np.array_equal(scene, make_demo_scene(96, 192, 0))
    assert read_frame_rgb(out_dir / "overlay.png").shape == (96, 192, 3)
    assert read_frame_rgb(out_dir / "heatmap.png").shape == (96, 192, 3)
    sal = np.load(out_dir / "saliency.npy")
    s = json.loads((out_dir / "summary.json").read_text())
    assert s["map_shape"] == list(sal.shape) and s["size"] == [96, 192]
    # the peak is on one of the three objects (within two level-8 cells of its centre)
    h, w = sal.shape
    cell = max(96 / h, 192 / w)
    pk = s["peak"]
    dist = {k: float(np.hypot(pk["x"] - fx * 192, pk["y"] - fy * 96)) for k, (fx, fy) in OBJECTS.items()}
    assert min(dist.values()) <= 2 * cell, dist
    assert str(out_dir) in out
    print(out, f"peak distance to the objects: {dist}")


@pytest.mark.parametrize(
    "case",
    ["missing", "text_png", "folder", "too_small"],
)
def test_image_bad_input_runtime_errors(tmp_path, capsys, case):
    if case == "missing":
        path, expect = tmp_path / "nope.png", "no such file"
    elif case == "text_png":
        path, expect = tmp_path / "notes.png", "as an image"
        path.write_text("this is not an image\n")
    elif case == "folder":
        path, expect = tmp_path / "adir.png", "folder"
        path.mkdir()
    else:
        path, expect = _write_png(tmp_path / "tiny.png", np.zeros((2, 2, 3), np.uint8)), "2x2"
    rc, out, err = _run(capsys, ["image", path, "--out", tmp_path / "o"])
    assert rc == 1, (out, err)
    assert expect in err, err
    if case != "too_small":
        assert path.name in err, err
    assert err.startswith("avsm image: error:"), err
    assert not (tmp_path / "o" / "summary.json").exists()
    print(err.strip())


def test_usage_errors(tmp_path, capsys):
    png = _write_png(tmp_path / "a.png", np.zeros((32, 32, 3), np.uint8))
    rc, _, err = _run(capsys, ["image", png, "--model", "no_such_model"])
    assert rc == 2 and "no_such_model" in err and "russell2014" in err, err
    print(err.strip())
    rc, _, err = _run(capsys, ["image", png, "--dtype", "float16"])
    assert rc == 2 and "--dtype" in err
    rc, _, err = _run(capsys, ["demo", "--size", "big"])
    assert rc == 2 and "--size" in err
    rc, _, err = _run(capsys, [])
    assert rc == 2 and "command" in err
    rc, _, err = _run(capsys, ["frobnicate"])
    assert rc == 2 and "frobnicate" in err


def test_cuda_unavailable_is_a_clear_error(tmp_path, capsys):
    if torch.cuda.is_available():
        pytest.skip("CUDA is available here: the unavailable-device path cannot be exercised")
    png = _write_png(tmp_path / "a.png", np.zeros((32, 32, 3), np.uint8))
    rc, _, err = _run(capsys, ["image", png, "--device", "cuda", "--out", tmp_path / "o"])
    assert rc == 1 and "--device cuda" in err and "CUDA" in err, err


def test_help_texts(capsys):
    for cmd, opts in (("image", ("--model", "--out", "--device", "--dtype", "PATH")),
                      ("demo", ("--out", "--size", "--seed")), ("models", ())):
        rc, out, _ = _run(capsys, [cmd, "--help"])
        assert rc == 0
        for o in opts:
            assert o in out, (cmd, o)
        assert "default" in out or cmd == "models"


def _installed_avsm() -> str:
    here = Path(sys.executable).parent / ("avsm.exe" if os.name == "nt" else "avsm")
    found = str(here) if here.is_file() else shutil.which("avsm")
    if found is None:
        pytest.skip("the 'avsm' console script is not installed (pip install . installs it)")
    return found


def test_installed_entry_point_default_out_dir_and_uniform_input(tmp_path):
    """The installed ``avsm`` script, for real: ``avsm image flat.png`` without --out writes to
    ./avsm_out/flat; a uniform image has no salience (exact zeros, no contour)."""
    _write_png(tmp_path / "flat.png", np.full((24, 32, 3), 128, np.uint8))
    r = subprocess.run([_installed_avsm(), "image", "flat.png"], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert r.returncode == 0, r.stderr
    d = tmp_path / "avsm_out" / "flat"
    sal = np.load(d / "saliency.npy")
    s = json.loads((d / "summary.json").read_text())
    assert sal.shape == tuple(s["map_shape"]) and np.all(sal == 0.0)
    assert s["contour"]["count"] == 0 and "constant" in r.stdout
    assert read_frame_rgb(d / "overlay.png").shape == (24, 32, 3)
    print(r.stdout)


def test_python_dash_m(tmp_path):
    r = subprocess.run([sys.executable, "-m", "avsm_torch.cli", "models"], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[0] in avsm_torch.list_models() and "russell2014" in r.stdout


def test_an_interruption_wrapped_by_a_c_extension_keeps_its_exit_code(monkeypatch, tmp_path, capsys):
    """A signal handler's exception raised inside a C extension's callback into Python comes back
    as a SystemError caused by it (numba loading a kernel): still 143 / 130, with the message."""
    import avsm_torch.cli as cli
    from avsm_torch.pipeline.errors import Terminated

    def wrapped(exc):
        def run(args):
            try:
                raise exc
            except BaseException as inner:
                raise SystemError("returned a result with an exception set") from inner
        return run

    for exc, code, text in [(Terminated("terminated"), 143, "terminated (SIGTERM)"), (KeyboardInterrupt(), 130, "interrupted")]:
        parser = cli.build_parser()
        args = parser.parse_args(["models"])
        monkeypatch.setattr(args, "func", wrapped(exc), raising=False)
        monkeypatch.setattr(cli, "build_parser", lambda a=args: type("P", (), {"parse_args": lambda self, argv: a, "print_usage": lambda self, f: None})())
        assert cli.main(["models"]) == code
        assert text in capsys.readouterr().err
        monkeypatch.undo()
