"""Compare this checkout's model outputs with those of another git revision, bit for bit.

    python tools/compare_revision.py --rev HEAD~3              # russell2014 + avsm1, float64 + float32
    python tools/compare_revision.py --rev v0.1 --models russell2014 --dtypes float64 --size 96x128

The other revision is checked out into a temporary ``git worktree`` (removed afterwards) and run
in a subprocess, so the two packages never share an interpreter. Both run the same seeded inputs:
three frames (smooth random texture, a disk and a bar on noise, a colour pop-out), each with a next
frame shifted by two pixels and a plane-wave ambiX frame for the audio models. For every map it
prints the max |diff| and the max |diff| relative to the map's peak; ``--exact`` makes any
non-zero difference an error (exit 1).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

RUNNER = r'''
import sys, torch
sys.path.insert(0, sys.argv[1])
import avsm_torch
assert avsm_torch.__file__.startswith(sys.argv[1]), avsm_torch.__file__
models, dtypes, size, out = sys.argv[2].split(","), sys.argv[3].split(","), sys.argv[4], sys.argv[5]
h, w = (int(v) for v in size.split("x"))
torch.manual_seed(0)
g = torch.Generator().manual_seed(1234)

def smooth(c):
    x = torch.rand(1, c, h // 8 + 2, w // 8 + 2, generator=g)
    return torch.nn.functional.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)

yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
frames = [smooth(3)]
disk = ((yy - 0.4 * h) ** 2 + (xx - 0.3 * w) ** 2 < (0.12 * h) ** 2).double()
bar = ((xx - 0.7 * w).abs() < 0.03 * w) & ((yy - 0.5 * h).abs() < 0.25 * h)
base = 0.3 + 0.1 * torch.rand(1, 3, h, w, generator=g).double()
frames.append((base + 0.6 * disk - 0.25 * bar.double()).clamp(0, 1).float())
pop = base.clone()
pop[:, 0] += 0.6 * disk
frames.append(pop.clamp(0, 1).float())
# plane wave from (azimuth 60 deg, elevation 10 deg), first-order ambiX (W, Y, Z, X), SN3D
import math
az, el = math.radians(60.0), math.radians(10.0)
s = torch.randn(1, 1, 4410, generator=g).double()
dirs = torch.tensor([1.0, math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)]).double()
sh = (dirs.view(1, 4, 1) * s)
res = {}
for name in models:
    for dt in dtypes:
        m = avsm_torch.create_model(name, dtype=dt) if "dtype" in avsm_torch.get_config(name) else avsm_torch.create_model(name)
        dtype = getattr(torch, dt)
        m = m.to(dtype)
        for i, f in enumerate(frames):
            f = f.to(dtype)
            nxt = torch.roll(f, shifts=2, dims=-1)
            with torch.no_grad():
                if name.startswith("russell") or name.startswith("itti"):
                    o = m(f)
                    maps = {"saliency": o.saliency}
                else:
                    o = m(f, next_frame=nxt, audio=sh.to(dtype))
                    maps = {k: getattr(o, k) for k in ("vsm", "asm", "avsm1", "avsm2", "avsm3")}
                    maps.update({"cm_" + k: v for k, v in o.conspicuity.items()})
            for k, v in maps.items():
                res[name + "/" + dt + "/input" + str(i) + "/" + k] = v.detach().double().clone()
torch.save(res, out)
'''


def run(repo: Path, models: str, dtypes: str, size: str, out: Path) -> dict:
    import torch

    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    subprocess.run([sys.executable, "-c", RUNNER, str(repo), models, dtypes, size, str(out)], check=True, env=env)
    return torch.load(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rev", required=True, help="git revision to compare with (e.g. HEAD~1, a tag, a hash)")
    ap.add_argument("--models", default="russell2014,avsm1")
    ap.add_argument("--dtypes", default="float64,float32")
    ap.add_argument("--size", default="96x160", help="HxW of the test frames (default 96x160)")
    ap.add_argument("--exact", action="store_true", help="exit 1 unless every map is bitwise equal")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="avsm-rev-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(HERE), "worktree", "add", "--detach", "--quiet", str(tree), a.rev], check=True)
        try:
            old = run(tree, a.models, a.dtypes, a.size, Path(tmp) / "old.pt")
        finally:
            subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(tree)], check=False)
        new = run(HERE, a.models, a.dtypes, a.size, Path(tmp) / "new.pt")
    worst = 0.0
    print(f"{'map':<48} {'max |diff|':>12} {'/ peak':>10}")
    for k in sorted(old):
        if k not in new:
            print(f"{k:<48} missing in this checkout")
            worst = float("inf")
            continue
        d = (old[k] - new[k]).abs().max().item() if old[k].shape == new[k].shape else float("inf")
        peak = old[k].abs().max().item()
        rel = d / peak if peak > 0 else d
        worst = max(worst, d)
        print(f"{k:<48} {d:12.3e} {rel:10.2e}")
    print(f"max |diff| over all {len(old)} maps: {worst:.3e} (revision {a.rev} vs this checkout)")
    return 1 if (a.exact and worst != 0.0) else 0


if __name__ == "__main__":
    sys.exit(main())
