"""Seed-paper fusion of conspicuity maps: VSM, ASM, AVSM1, AVSM2, AVSM3 (ALGORITHM.md §8.4).

Every conspicuity map CM_X is rescaled with R = Lin_[0,1] (per image), then

    VSM   = Σ_{X∈{I,C,O,M}} w_X R(CM_X)          (¼ each)
    ASM   = R(CM_A)
    AVSM1 = Σ_{X∈{I,C,O,M,A}} w_X R(CM_X)        (⅕ each)
    AVSM2 = ½ [R(VSM) + R(CM_A)]
    AVSM3 = R(VSM) + R(CM_A) + R(VSM)·R(CM_A)    (then R, with ``avsm3_rescale``)

Absent audio. When the auditory conspicuity map is identically zero for an image (no audio
given, or a silent or constant audio frame) the audio carries no information. With
``absent="renormalize"`` (default) its weight is dropped and the remaining weights are
renormalised to sum 1, per image: AVSM1 then *equals* the visual combination VSM, and
AVSM2 and AVSM3 equal R(VSM) — the seed's "falls back to the visual channels". With
``absent="zero"`` the printed formulas are used literally (A keeps its weight, contributes 0).
The visual channels always keep their weights: a still scene has zero motion salience, and
VSM = ¼(R(I) + R(C) + R(O) + 0) as the seed's equation says.
"""
from __future__ import annotations

from typing import Dict, List, NamedTuple

import torch
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.normalization import itti_normalize, lin_rescale
from ..proto.core import CHANNELS

__all__ = ["FusionMaps", "SeedFusion", "VISUAL", "OUTPUTS"]

#: The channels of VSM: I, C, O, M.
VISUAL = CHANNELS[:4]


class FusionMaps(NamedTuple):
    """The five saliency maps, each (B, 1, h, w) in [0, 1] (AVSM3 in [0, 3] if not rescaled)."""

    vsm: Tensor
    asm: Tensor
    avsm1: Tensor
    avsm2: Tensor
    avsm3: Tensor


#: Names of the fused maps (the fields of :class:`FusionMaps`; also the zoo's AVSMNet models).
OUTPUTS = FusionMaps._fields


class SeedFusion(nn.Module):
    """VSM / ASM / AVSM1-3 from the conspicuity maps of the channels present.

    Args:
        channels: channel names in the order of the conspicuity tensor's channel axis.
        vsm_weights: weights of I, C, O, M in VSM (¼ each).
        avsm1_weights: weights of I, C, O, M, A in AVSM1 (⅕ each).
        avsm2_weights: weights of R(VSM) and R(A) in AVSM2 (½ each).
        avsm3_rescale: apply R to AVSM3 (default True).
        final_rescale: apply R to VSM, AVSM1 and AVSM2 (default False).
        norm_before_rescale: use R(N(CM)) instead of R(CM) (default False).
        absent: ``"renormalize"`` (default) or ``"zero"`` (see the module docstring).
        norm_m: range M of N when ``norm_before_rescale``.

    Shape:
        - Input: (B, n_channels, h, w) conspicuity maps.
        - Output: :class:`FusionMaps`.

    Examples:
        >>> import torch, avsm_torch
        >>> fusion = avsm_torch.create_model("avsm1").fusion
        >>> maps = fusion(torch.rand(1, 5, 6, 8))
        >>> maps.avsm1.shape, float(maps.vsm.max()) <= 1.0
        (torch.Size([1, 1, 6, 8]), True)
    """

    def __init__(
        self,
        channels: List[str],
        vsm_weights: Dict[str, float],
        avsm1_weights: Dict[str, float],
        avsm2_weights: Dict[str, float],
        avsm3_rescale: bool = True,
        final_rescale: bool = False,
        norm_before_rescale: bool = False,
        absent: str = "renormalize",
        norm_m: float = 10.0,
    ) -> None:
        super().__init__()
        if absent not in ("renormalize", "zero"):
            raise ValueError(f"absent: expected 'renormalize' or 'zero', got {absent!r}")
        for name, weights, allowed in (
            ("vsm_weights", vsm_weights, VISUAL),
            ("avsm1_weights", avsm1_weights, CHANNELS),
            ("avsm2_weights", avsm2_weights, ("vsm", "audio")),
        ):
            bad = [k for k in weights if k not in allowed]
            if bad:
                raise ValueError(f"{name}: unknown channel(s) {bad}; expected keys from {allowed}")
        wv = [float(vsm_weights.get(c, 0.0)) if c in VISUAL else 0.0 for c in channels]
        w1 = [float(avsm1_weights.get(c, 0.0)) for c in channels]
        register_fixed(self, "w_vsm", torch.tensor(wv, dtype=torch.float64))
        register_fixed(self, "w_avsm1", torch.tensor(w1, dtype=torch.float64))
        self.w2_vsm = float(avsm2_weights.get("vsm", 0.5))
        self.w2_audio = float(avsm2_weights.get("audio", 0.5))
        self.audio_index = channels.index("audio") if "audio" in channels else -1
        self.avsm3_rescale = bool(avsm3_rescale)
        self.final_rescale = bool(final_rescale)
        self.norm_before_rescale = bool(norm_before_rescale)
        self.renormalize = absent == "renormalize"
        self.norm_m = float(norm_m)

    def _weighted(self, r: Tensor, w: Tensor, present: Tensor) -> Tensor:
        w = w.to(r.dtype).view(1, -1)
        if self.renormalize:
            w = w * present
            total = w.sum(dim=1, keepdim=True)
            w = torch.where(total > 0, w / torch.where(total > 0, total, torch.ones_like(total)), w)
        return (r * w.unsqueeze(-1).unsqueeze(-1)).sum(dim=1, keepdim=True)

    def forward(self, cm: Tensor) -> FusionMaps:
        x = itti_normalize(cm, self.norm_m) if self.norm_before_rescale else cm
        r = lin_rescale(x, 0.0, 1.0)
        present = torch.ones(cm.shape[0], cm.shape[1], dtype=cm.dtype, device=cm.device)
        if self.audio_index >= 0:
            heard = (cm[:, self.audio_index].abs().amax(dim=(-2, -1)) > 0).to(cm.dtype)
            present[:, self.audio_index] = heard
        vsm = self._weighted(r, self.w_vsm, present)
        avsm1 = self._weighted(r, self.w_avsm1, present)
        if self.final_rescale:
            vsm = lin_rescale(vsm, 0.0, 1.0)
            avsm1 = lin_rescale(avsm1, 0.0, 1.0)
        if self.audio_index >= 0:
            asm = r[:, self.audio_index : self.audio_index + 1]
            has_audio = present[:, self.audio_index].view(-1, 1, 1, 1)
        else:
            asm = torch.zeros_like(vsm)
            has_audio = torch.zeros_like(vsm[:, :, :1, :1])
        rv = lin_rescale(vsm, 0.0, 1.0)
        w2v = torch.full_like(has_audio, self.w2_vsm)
        w2a = torch.full_like(has_audio, self.w2_audio)
        if self.renormalize:
            w2a = w2a * has_audio
            w2v = torch.where(has_audio > 0, w2v, torch.ones_like(w2v))
            norm = w2v + w2a
            w2v = w2v / norm
            w2a = w2a / norm
        avsm2 = w2v * rv + w2a * asm
        if self.final_rescale:
            avsm2 = lin_rescale(avsm2, 0.0, 1.0)
        avsm3 = rv + asm + rv * asm
        if self.avsm3_rescale:
            avsm3 = lin_rescale(avsm3, 0.0, 1.0)
        return FusionMaps(vsm, asm, avsm1, avsm2, avsm3)
