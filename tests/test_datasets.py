"""Readers of eye-tracking folders (MIT1003, CAT2000, Salient360!) on fixtures written here."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch

from avsm_torch.datasets import (dataset_format, read_cat2000, read_dataset, read_mit1003, read_salient360,
                                 read_salient360_file)

POINTS = {"a": [(10, 20), (40, 50), (90, 30)], "b": [(5, 5), (120, 80)]}  # (x, y) on 96x128


def _binary(points, h=96, w=128):
    m = np.zeros((h, w), np.uint8)
    for x, y in points:
        m[y, x] = 255
    return m


def _blur(points, h=96, w=128, s=6.0):
    yy, xx = np.mgrid[0:h, 0:w]
    d = sum(np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * s * s)) for x, y in points)
    return np.rint(255 * d / d.max()).astype(np.uint8)


def write_mit1003(root, jpeg=True):
    (root / "ALLSTIMULI").mkdir(parents=True)
    (root / "ALLFIXATIONMAPS").mkdir()
    rng = np.random.default_rng(0)
    for name, pts in POINTS.items():
        cv2.imwrite(str(root / "ALLSTIMULI" / f"{name}.jpeg"), rng.integers(0, 255, (96, 128, 3), dtype=np.uint8))
        ext = "jpg" if jpeg else "png"
        cv2.imwrite(str(root / "ALLFIXATIONMAPS" / f"{name}_fixPts.{ext}"), _binary(pts))
        cv2.imwrite(str(root / "ALLFIXATIONMAPS" / f"{name}_fixMap.{ext}"), _blur(pts))
    return root


def write_cat2000(root):
    from scipy.io import savemat

    for cat, names in {"Action": ["001"], "Art": ["001"]}.items():
        for d in ("Stimuli", "FIXATIONMAPS", "FIXATIONLOCS"):
            (root / d / cat).mkdir(parents=True, exist_ok=True)
        for n in names:
            pts = POINTS["a"] if cat == "Action" else POINTS["b"]
            cv2.imwrite(str(root / "Stimuli" / cat / f"{n}.jpg"), np.full((96, 128, 3), 128, np.uint8))
            cv2.imwrite(str(root / "FIXATIONMAPS" / cat / f"{n}.jpg"), _blur(pts))
            savemat(str(root / "FIXATIONLOCS" / cat / f"{n}.mat"), {"fixLocs": (_binary(pts) > 0).astype(np.uint8)})
    return root


def test_mit1003_reads_points_densities_and_stimuli(tmp_path):
    root = write_mit1003(tmp_path / "mit")
    assert dataset_format(root) == "mit1003"
    samples = read_mit1003(root)
    assert [s.name for s in samples] == ["a", "b"]
    for s in samples:
        pts = POINTS[s.name]
        expected = torch.from_numpy(_binary(pts) > 0).float()
        assert torch.equal(s.fixations, expected), s.name  # JPEG ringing removed by the half-max threshold
        assert s.density is not None and s.density.shape == (96, 128)
        y, x = np.unravel_index(int(torch.argmax(s.density)), (96, 128))
        assert (int(x), int(y)) in pts
        assert s.stimulus is not None and s.stimulus.name == f"{s.name}.jpeg"


def test_mit1003_png_and_missing(tmp_path):
    root = write_mit1003(tmp_path / "mit", jpeg=False)
    assert [int(s.fixations.sum()) for s in read_mit1003(root)] == [3, 2]
    with pytest.raises(FileNotFoundError, match="ALLFIXATIONMAPS"):
        read_mit1003(tmp_path)


def test_cat2000_reads_mat_locations(tmp_path):
    root = write_cat2000(tmp_path / "cat")
    assert dataset_format(root) == "cat2000"
    samples = read_dataset(root)
    assert [s.name for s in samples] == ["Action/001", "Art/001"]
    assert [int(s.fixations.sum()) for s in samples] == [3, 2]
    assert samples[0].fixations[20, 10] == 1 and samples[1].fixations[80, 120] == 1
    assert samples[0].density.shape == (96, 128) and samples[0].stimulus.name == "001.jpg"


def _salient360_rows(frames):
    lines = ["Idx, longitude, latitude, start time, duration, start frame, end frame"]
    for i, (x, y, f0, f1) in enumerate(frames):
        lines.append(f"{i}, {x}, {y}, {f0 / 10:.2f}, {(f1 - f0 + 1) / 10:.2f}, {f0}, {f1}")
    return "\n".join(lines) + "\n"


def test_salient360_video_list_per_frame(tmp_path):
    f = tmp_path / "clip_fixations.csv"
    # normalised (x, y); a fixation spanning frames 1-2 belongs to both
    f.write_text(_salient360_rows([(0.5, 0.5, 0, 0), (0.25, 0.25, 1, 2), (0.999, 0.1, 2, 2)]))
    samples = read_salient360_file(f, (64, 128))
    assert [(s.name, s.frame, int(s.fixations.sum())) for s in samples] == [("clip#0", 0, 1), ("clip#1", 1, 1), ("clip#2", 2, 2)]
    # (0.5, 0.5) -> pixel centre (63.5, 31.5) -> rounds to column 64, row 32
    assert samples[0].fixations[32, 64] == 1
    assert torch.allclose(samples[0].points, torch.tensor([[63.5, 31.5]], dtype=torch.float64))
    # x = 0.999 -> column 127.37 -> rounds to 127 (wraps to 0 only past the last centre + 1/2)
    assert samples[2].fixations[6, 127] == 1


def test_salient360_image_lists_and_folder(tmp_path):
    (tmp_path / "P1_fixations.txt").write_text("Idx longitude latitude start duration\n0 0.1 0.5 0 200\n1 0.9 0.5 200 300\n")
    (tmp_path / "P2_fixations.csv").write_text("Idx,longitude,latitude,start,duration\n0,0.5,0.0,0,100\n")
    samples = read_salient360(tmp_path, (50, 100))
    assert [(s.name, s.frame, int(s.fixations.sum())) for s in samples] == [("P1", None, 2), ("P2", None, 1)]
    assert samples[1].fixations[0, 50] == 1  # latitude 0 = top row (clamped)
    with pytest.raises(ValueError, match="normalised longitude and latitude"):
        (tmp_path / "bad.csv").write_text("Idx,lon,lat,s,d\n0,180,45,0,1\n")
        read_salient360(tmp_path, (50, 100))


def test_salient360_needs_a_size(tmp_path):
    (tmp_path / "x.csv").write_text("Idx,lon,lat,s,d\n0,0.5,0.5,0,1\n")
    with pytest.raises(ValueError, match="size"):
        read_dataset(tmp_path)
    assert math.isclose(float(read_dataset(tmp_path, (10, 20))[0].fixations.sum()), 1.0)
