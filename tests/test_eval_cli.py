"""``avsm eval`` and avsm_torch.pipeline.evaluation on fixtures written here."""
from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
import torch

from avsm_torch import metrics as M
from avsm_torch.cli import main
from avsm_torch.pipeline.evaluation import default_sigma, evaluate, load_fixations, load_maps, pair_maps

from test_datasets import POINTS, write_mit1003

H, W = 32, 64
FRAMES = {0: [(0.25, 0.5), (0.3, 0.45)], 1: [(0.6, 0.3)], 3: [(0.9, 0.6), (0.1, 0.5)]}  # normalised (x, y)


def _run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture()
def video(tmp_path):
    """A 4-frame .npy stack of maps equal to the sphere densities of a Salient360! list, plus the list."""
    lines = ["Idx, longitude, latitude, start time, duration, start frame, end frame"]
    maps = np.zeros((4, H, W), np.float32)
    i = 0
    for k, pts in FRAMES.items():
        for x, y in pts:
            lines.append(f"{i}, {x}, {y}, {k / 10}, 0.1, {k}, {k}")
            i += 1
        maps[k] = M.fixation_density(torch.tensor(pts, dtype=torch.float64), (H, W), 3.34, "normalized", sphere=True).numpy()
    (tmp_path / "clip_fixations.csv").write_text("\n".join(lines) + "\n")
    np.save(tmp_path / "avsm1.npy", maps)
    return tmp_path


def test_eval_json_on_a_stack_with_salient360_fixations(video, capsys):
    rc, out, err = _run(capsys, ["eval", "--maps", video / "avsm1.npy", "--fixations", video / "clip_fixations.csv",
                                 "--sphere", "--json", "--metrics", "all"])
    assert rc == 0, err
    res = json.loads(out)
    assert res["count"] == 3 and [r["name"] for r in res["images"]] == ["clip#0", "clip#1", "clip#3"]
    assert res["sphere"] is True and res["sigma"] == pytest.approx(3.34)
    for r in res["images"]:  # each map is its frame's density: the analytic case end to end
        assert r["cc"] == pytest.approx(1.0, abs=1e-6)
        assert r["sim"] == pytest.approx(1.0, abs=1e-5)
        assert r["kld"] == pytest.approx(0.0, abs=1e-5)
        assert r["auc_judd"] > 0.9 and r["nss"] > 2
    for m in res["metrics"]:
        assert res["mean"][m] == pytest.approx(np.mean([r[m] for r in res["images"]]))
    assert set(res["metrics"]) >= {"auc_judd", "auc_borji", "auc_shuffled", "nss", "cc", "kld", "sim", "information_gain"}


def test_eval_table_and_shuffled_maps_score_lower(video, capsys):
    maps = np.load(video / "avsm1.npy")
    np.save(video / "rolled.npy", np.roll(maps, W // 2, axis=2))  # every map turned by 180 degrees
    rc, out, _ = _run(capsys, ["eval", "--maps", video / "avsm1.npy", "--fixations", video / "clip_fixations.csv",
                               "--sphere", "--metrics", "auc_judd,nss,cc"])
    assert rc == 0
    lines = out.strip().splitlines()
    assert lines[0].split() == ["image", "fix", "auc_judd", "nss", "cc"]
    assert lines[-1].startswith("mean (3)") and len(lines) == 3 + 4
    good = [float(v) for v in lines[-1].split()[2:]]
    rc, out, _ = _run(capsys, ["eval", "--maps", video / "rolled.npy", "--fixations", video / "clip_fixations.csv",
                               "--sphere", "--metrics", "auc_judd,nss,cc"])
    bad = [float(v) for v in out.strip().splitlines()[-1].split()[2:]]
    assert all(g > b for g, b in zip(good, bad)), (good, bad)


def test_eval_mit_folder_with_png_maps(tmp_path, capsys):
    root = write_mit1003(tmp_path / "mit", jpeg=False)
    maps = tmp_path / "maps"
    maps.mkdir()
    for name, pts in POINTS.items():  # maps at half size: resized to the fixation grid
        m = np.zeros((48, 64), np.uint8)
        for x, y in pts:
            m[y // 2, x // 2] = 255
        cv2.imwrite(str(maps / f"{name}.png"), cv2.GaussianBlur(m, (0, 0), 3))
    rc, out, err = _run(capsys, ["eval", "--maps", maps, "--fixations", root, "--json"])
    assert rc == 0, err
    res = json.loads(out)
    assert [r["name"] for r in res["images"]] == ["a", "b"] and [r["fixations"] for r in res["images"]] == [3, 2]
    assert res["mean"]["auc_judd"] > 0.9 and res["mean"]["cc"] > 0.5


def test_eval_model_over_a_dataset_with_progress(tmp_path, capsys):
    root = write_mit1003(tmp_path / "mit", jpeg=False)
    rc, out, err = _run(capsys, ["eval", "--model", "russell2014", "--dataset", root, "--metrics", "nss,auc_judd"])
    assert rc == 0, err
    assert "avsm eval" in err and "image" in err  # the progress bar
    last = out.strip().splitlines()[-1].split()
    assert last[:2] == ["mean", "(2)"] and all(math.isfinite(float(v)) for v in last[2:])


def test_pairing_and_loading(video):
    maps = load_maps(video / "avsm1.npy")
    assert [n for n, _ in maps] == ["avsm1#0", "avsm1#1", "avsm1#2", "avsm1#3"]
    samples = load_fixations(video / "clip_fixations.csv", (H, W))
    pairs = pair_maps(maps, samples)
    assert [s.frame for _, s in pairs] == [0, 1, 3]
    assert torch.equal(pairs[2][0], maps[3][1])
    res = evaluate(pairs, ["information_gain"], sphere=True, baseline="uniform")
    assert all(r["information_gain"] > 0 for r in res["images"])  # sharper than uniform where people look
    assert default_sigma((100, 400), False) == pytest.approx(10.0)


@pytest.mark.parametrize("argv, code, text", [
    (["eval"], 2, "either --maps with --fixations"),
    (["eval", "--maps", "x.npy"], 2, "--maps and --fixations go together"),
    (["eval", "--maps", "x.npy", "--fixations", "y.npy", "--model", "russell2014"], 2, "either"),
    (["eval", "--maps", "nope.npy", "--fixations", "y.npy", "--metrics", "nss,xyz"], 2, "unknown metric xyz"),
    (["eval", "--maps", "nope.npy", "--fixations", "y.npy"], 1, "--maps: no such file"),
    (["eval", "--model", "nosuchmodel", "--dataset", "."], 2, "unknown model"),
])
def test_eval_errors(argv, code, text, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, argv)
    assert rc == code and text in err, err
