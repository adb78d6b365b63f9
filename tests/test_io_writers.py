"""Atomic writers: nothing that looks complete after a failure; VideoWriter; MapStackWriter."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import avsm_torch.io.writers as writers_mod
from avsm_torch.io import (
    JsonLinesWriter,
    MapStackWriter,
    VideoReader,
    VideoWriter,
    read_frame_rgb,
    save_image_atomic,
    save_json_atomic,
    save_npy_atomic,
)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".partial" in p.name)


class Boom(RuntimeError):
    pass


# -- npy / json / image -------------------------------------------------------------------------


def test_save_npy_round_trip(tmp_path):
    a = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    p = save_npy_atomic(tmp_path / "a.npy", a)
    np.testing.assert_array_equal(np.load(p), a)
    t = torch.linspace(0, 1, 5, dtype=torch.float64)
    np.testing.assert_array_equal(np.load(save_npy_atomic(tmp_path / "t.npy", t)), t.numpy())
    assert leftovers(tmp_path) == []


def test_save_npy_failure_leaves_no_file(tmp_path, monkeypatch):
    def failing_save(f, arr, allow_pickle=False):
        f.write(b"\x93NUMPY partial")
        raise Boom("disk full")

    monkeypatch.setattr(writers_mod.np, "save", failing_save)
    with pytest.raises(Boom):
        save_npy_atomic(tmp_path / "a.npy", np.zeros(3))
    assert not (tmp_path / "a.npy").exists() and leftovers(tmp_path) == []


def test_save_npy_failure_keeps_previous_file(tmp_path, monkeypatch):
    p = save_npy_atomic(tmp_path / "a.npy", np.ones(3))
    monkeypatch.setattr(writers_mod.np, "save", lambda *a, **k: (_ for _ in ()).throw(Boom()))
    with pytest.raises(Boom):
        save_npy_atomic(p, np.zeros(3))
    np.testing.assert_array_equal(np.load(p), np.ones(3))


def test_save_json(tmp_path):
    obj = {"frames": 12, "model": "avsm1", "timings": {"decode_s": 0.5}}
    p = save_json_atomic(tmp_path / "summary.json", obj)
    assert json.loads(p.read_text()) == obj
    with pytest.raises(ValueError):
        save_json_atomic(tmp_path / "bad.json", {"x": float("nan")})
    with pytest.raises(TypeError):
        save_json_atomic(tmp_path / "bad2.json", {"x": object()})
    assert sorted(q.name for q in tmp_path.iterdir()) == ["summary.json"]


def test_missing_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="path: the folder"):
        save_npy_atomic(tmp_path / "no" / "a.npy", np.zeros(1))


def test_save_image_round_trip(tmp_path):
    rgb = np.random.default_rng(1).integers(0, 256, size=(9, 13, 3), dtype=np.uint8)
    p = save_image_atomic(tmp_path / "x.png", rgb)
    np.testing.assert_array_equal(read_frame_rgb(p), rgb)
    with pytest.raises(TypeError, match="image: expected dtype uint8"):
        save_image_atomic(tmp_path / "y.png", rgb.astype(np.float32))


# -- video ------------------------------------------------------------------------------------------


def gradient_frames(n, h=64, w=96):
    y, x = np.mgrid[0:h, 0:w]
    for j in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[..., 0] = (x * 255 // (w - 1)).astype(np.uint8)  # red ramps left to right
        f[..., 1] = (y * 255 // (h - 1)).astype(np.uint8)  # green ramps top to bottom
        f[..., 2] = (j * 20) % 256
        yield f


def test_video_writer_round_trip(tmp_path):
    frames = list(gradient_frames(12))
    with VideoWriter(tmp_path / "out.mp4", 10.0, (64, 96)) as w:
        assert leftovers(tmp_path) != [] and not (tmp_path / "out.mp4").exists()
        for f in frames:
            w.write(f)
    assert w.frames_written == 12 and leftovers(tmp_path) == []
    r = VideoReader(tmp_path / "out.mp4", rate=10.0)
    assert r.frame_count == 12 and r.fps == pytest.approx(10.0) and r.size == (64, 96)
    errs = [np.abs(f.astype(int) - frames[k].astype(int)).mean() for k, _, f in r]
    assert len(errs) == 12 and max(errs) < 6.0  # RGB order kept, lossy codec
    print(f"VideoWriter round trip: mean |error| per frame <= {max(errs):.2f} grey levels")


def test_video_writer_failure_leaves_no_file(tmp_path):
    with pytest.raises(Boom):
        with VideoWriter(tmp_path / "out.mp4", 10.0, (64, 96)) as w:
            for f in gradient_frames(3):
                w.write(f)
            raise Boom("model crashed")
    assert not (tmp_path / "out.mp4").exists() and leftovers(tmp_path) == []


def test_video_writer_no_frames_is_an_error(tmp_path):
    w = VideoWriter(tmp_path / "out.mp4", 10.0, (64, 96))
    with pytest.raises(RuntimeError, match="no frame"):
        w.close()
    assert not (tmp_path / "out.mp4").exists() and leftovers(tmp_path) == []


def test_video_writer_abandoned_leaves_no_file(tmp_path):
    w = VideoWriter(tmp_path / "out.mp4", 10.0, (64, 96))
    w.write(next(gradient_frames(1)))
    del w  # never closed
    assert not (tmp_path / "out.mp4").exists() and leftovers(tmp_path) == []


def test_video_writer_bad_input(tmp_path):
    with pytest.raises(ValueError, match="path: OpenCV cannot open"):
        VideoWriter(tmp_path / "out.notavideo", 10.0, (64, 96))
    for fps in (0, -5.0, float("nan")):
        with pytest.raises(ValueError, match="fps"):
            VideoWriter(tmp_path / "out.mp4", fps, (64, 96))
    with pytest.raises(ValueError, match="size"):
        VideoWriter(tmp_path / "out.mp4", 10.0, (64,))
    with pytest.raises(FileNotFoundError, match="folder"):
        VideoWriter(tmp_path / "nope" / "out.mp4", 10.0, (64, 96))
    with VideoWriter(tmp_path / "out.mp4", 10.0, (64, 96)) as w:
        with pytest.raises(ValueError, match=r"frame: expected size \(H, W\) = \(64, 96\)"):
            w.write(np.zeros((96, 64, 3), np.uint8))
        with pytest.raises(TypeError, match="frame: expected dtype uint8"):
            w.write(np.zeros((64, 96, 3), np.float32))
        with pytest.raises(ValueError, match="frame: expected shape"):
            w.write(np.zeros((64, 96), np.uint8))
        w.write(np.zeros((64, 96, 3), np.uint8))
    with pytest.raises(RuntimeError, match="closed"):
        w.write(np.zeros((64, 96, 3), np.uint8))
    assert leftovers(tmp_path) == []


# -- map stacks ---------------------------------------------------------------------------------------


def test_map_stack_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    maps = [rng.random((23, 29)) for _ in range(7)]
    with MapStackWriter(tmp_path / "vsm.npy", (23, 29)) as w:
        for i, m in enumerate(maps):
            # numpy float64, torch (1, 1, h, w) float32 and torch (1, h, w) float64 all accepted
            w.write(m if i % 3 == 0 else torch.from_numpy(m).float()[None, None] if i % 3 == 1 else torch.from_numpy(m)[None])
        assert not (tmp_path / "vsm.npy").exists()
    out = np.load(tmp_path / "vsm.npy")
    assert out.shape == (7, 23, 29) and out.dtype == np.float32
    np.testing.assert_array_equal(out, np.stack(maps).astype(np.float32))
    mm = np.load(tmp_path / "vsm.npy", mmap_mode="r")
    assert mm.shape == (7, 23, 29)
    assert leftovers(tmp_path) == []


def test_map_stack_header_is_standard(tmp_path):
    with MapStackWriter(tmp_path / "m.npy", (2, 3)) as w:
        for _ in range(12345):
            w.write(np.zeros((2, 3), np.float32))
    with open(tmp_path / "m.npy", "rb") as f:
        version = np.lib.format.read_magic(f)
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        assert version == (1, 0) and shape == (12345, 2, 3) and not fortran and dtype == np.float32
        data_at = f.tell()
    assert data_at % 64 == 0  # data aligned as the NPY format asks
    assert (tmp_path / "m.npy").stat().st_size == data_at + 12345 * 6 * 4


def test_map_stack_empty(tmp_path):
    MapStackWriter(tmp_path / "e.npy", (4, 5)).close()
    assert np.load(tmp_path / "e.npy").shape == (0, 4, 5)


def test_map_stack_failure_leaves_no_file(tmp_path):
    with pytest.raises(Boom):
        with MapStackWriter(tmp_path / "asm.npy", (4, 5)) as w:
            w.write(np.zeros((4, 5)))
            raise Boom()
    assert not (tmp_path / "asm.npy").exists() and leftovers(tmp_path) == []


def test_map_stack_bad_input(tmp_path):
    with MapStackWriter(tmp_path / "m.npy", (4, 5)) as w:
        with pytest.raises(ValueError, match=r"m: expected a map of shape \(h, w\) = \(4, 5\)"):
            w.write(np.zeros((5, 4)))
        with pytest.raises(ValueError, match="m: expected a map"):
            w.write(np.zeros((2, 4, 5)))
        with pytest.raises(ValueError, match="NaN"):
            w.write(np.full((4, 5), np.nan))
        with pytest.raises(TypeError, match="m: expected a floating-point"):
            w.write(np.zeros((4, 5), np.int32))
        w.write(np.zeros((4, 5)))
    assert np.load(tmp_path / "m.npy").shape == (1, 4, 5)  # rejected frames were not written
    with pytest.raises(ValueError, match="size"):
        MapStackWriter(tmp_path / "x.npy", (0, 5))


# -- JSON lines ---------------------------------------------------------------------------------


def test_json_lines_round_trip(tmp_path):
    with JsonLinesWriter(tmp_path / "p.jsonl") as w:
        w.write({"frame": 0, "boxes": [[1.5, 2, 3, 4]]})
        w.write({"frame": 1, "boxes": []})
        assert not (tmp_path / "p.jsonl").exists()  # not before the commit
    lines = (tmp_path / "p.jsonl").read_text().splitlines()
    assert lines == ['{"frame":0,"boxes":[[1.5,2,3,4]]}', '{"frame":1,"boxes":[]}'] and w.lines_written == 2
    assert leftovers(tmp_path) == []


def test_json_lines_failure_leaves_no_file(tmp_path):
    with pytest.raises(Boom):
        with JsonLinesWriter(tmp_path / "p.jsonl") as w:
            w.write({"frame": 0})
            raise Boom()
    assert not (tmp_path / "p.jsonl").exists() and leftovers(tmp_path) == []
    w = JsonLinesWriter(tmp_path / "q.jsonl")
    with pytest.raises(ValueError):
        w.write({"score": float("nan")})
    w.abort()
    with pytest.raises(RuntimeError, match="aborted"):
        w.close()
    with pytest.raises(RuntimeError, match="closed"):
        w.write({})
    assert not (tmp_path / "q.jsonl").exists() and leftovers(tmp_path) == []
