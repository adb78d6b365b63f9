"""``Itti1998``: the Itti–Koch–Niebur saliency map as D. Walther's SaliencyToolbox computes it by default.

Pipeline (ITTI.md): feature images (RG, BY, I) → dyadic pyramids → Gabor orientation maps on the
intensity pyramid → centre-surround maps at the map level (nearest resampling, |X_c − X_s|, border
attenuation) → N(·; [0, 10]) per map → sum over pairs, N(·; [0, 0]) per sub-channel → sum over a
feature's sub-channels and N(·; [0, 0]) when it has several → weight w_f / P_f / n_F → sum →
N(·; [0, 2]).  All sub-channels travel in the channel dimension; only the few pyramid levels
(and the centre-surround pairs while resampling) are looped over in Python.
"""
from __future__ import annotations

import inspect
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

import torch
from torch import Tensor, nn

from ..precision import FixedPrecision, register_fixed
from .across_scale import AcrossScaleDifference
from .features import IttiFeatures
from .gabor import BORDERS, GaborOrientation
from .normalization import IterativeNormalization, LocalMaxNormalization
from .pyramid import DyadicPyramid, dyadic_sizes
from ..ops.tracing import is_tracing
from ..models.batching import run_image_list
from ..models.configured import ConfiguredModel

__all__ = ["FEATURES", "NORMTYPES", "IttiOutput", "Itti1998", "build_itti1998"]

FEATURES = ("color", "intensity", "orientation")
NORMTYPES = ("iterative", "localmax")


class IttiOutput(NamedTuple):
    """Saliency map (B, 1, h, w) and the weighted conspicuity maps by feature name, each (B, 1, h, w).

    Examples:
        >>> import torch
        >>> out = Itti1998()(torch.rand(1, 3, 64, 64))
        >>> out.saliency.shape
        torch.Size([1, 1, 4, 4])
    """

    saliency: Tensor
    conspicuity: Dict[str, Tensor]


class Itti1998(FixedPrecision, ConfiguredModel):
    """SaliencyToolbox default bottom-up saliency (``defaultSaliencyParams`` + ``makeSaliencyMap``).

    Args:
        features: feature names in combination order, from ``color``, ``intensity``, ``orientation``.
        weights: one weight per feature.
        pyramid_type: ``"dyadic"`` (the only one implemented).
        min_level, max_level: centre levels c = min_level .. max_level (3 .. 5).
        min_delta, max_delta: surround offsets δ = min_delta .. max_delta (3 .. 4).
        map_level: output level (5: 1/16 of the input per side).
        normtype: ``"iterative"`` (toolbox default) or ``"localmax"``.
        num_iter: iterations of the iterative normalisation (3).
        gabor_period, gabor_sigma, gabor_elongation, gabor_size, gabor_phases: Gabor parameters.
        orientations: Gabor angles in degrees.
        ori_compute_mode: ``"efficient"``: orientation only on the levels the pairs use.
        color_threshold: absolute threshold on max(r, g, b) below which colour is zeroed (0.1).
        exclusion_mask: must be ``None`` (the toolbox default, no mask).
        gabor_border: ``"toolbox"`` (recorded Octave row factors, ITTI.md §6.3) or ``"zero"``.

    The fixed weights are non-persistent buffers with float64 masters (``.float()``/``.double()``
    re-cast them from the masters, :mod:`avsm_torch.precision`); the computation runs in the
    input's dtype (float64 for toolbox-exact maps, float32 for speed; float16/bfloat16 inputs are
    computed in float32 and the maps returned in the input's dtype) with per-size operators built
    once on the host in float64 and cached per dtype and device.

    Shape:
        - Input: (B, 3, H, W), float16/bfloat16/float32/float64 in [0, 1] or uint8 (divided by 255, float32);
          the shorter side must give ``max(map_level, min_level + min_delta)`` pyramid levels
          (32 px for the defaults).
        - Output: :class:`IttiOutput` with ``saliency`` (B, 1, h, w), h × w the size of the map
          level (⌊H/16⌋ × ⌊W/16⌋ by default), and ``conspicuity[name]`` (B, 1, h, w)
          (:meth:`output_shape` gives it without running the model).
        - Input may also be a list of (3, H_i, W_i) images of any sizes: the output is then a list
          with, for each image, the output of the model on that image alone (batch dimension 1).

    Examples:
        >>> m = Itti1998()
        >>> out = m(torch.rand(1, 3, 240, 320))
        >>> out.saliency.shape, sorted(out.conspicuity)
        (torch.Size([1, 1, 15, 20]), ['color', 'intensity', 'orientation'])
    """

    def __init__(
        self,
        features: Sequence[str] = FEATURES,
        weights: Sequence[float] = (1.0, 1.0, 1.0),
        pyramid_type: str = "dyadic",
        min_level: int = 3,
        max_level: int = 5,
        min_delta: int = 3,
        max_delta: int = 4,
        map_level: int = 5,
        normtype: str = "iterative",
        num_iter: int = 3,
        gabor_period: float = 7.0,
        gabor_sigma: float = 2.3333,
        gabor_elongation: float = 1.0,
        gabor_size: int = 9,
        gabor_phases: Sequence[float] = (0.0, 90.0),
        orientations: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        ori_compute_mode: str = "efficient",
        color_threshold: float = 0.1,
        exclusion_mask: Optional[Any] = None,
        gabor_border: str = "toolbox",
    ) -> None:
        super().__init__()
        features = [str(f) for f in features]
        if len(features) == 0 or any(f not in FEATURES for f in features) or len(set(features)) != len(features):
            raise ValueError(f"features: expected distinct names from {FEATURES}, got {features}")
        if len(weights) != len(features):
            raise ValueError(f"weights: expected one weight per feature ({len(features)}), got {list(weights)}")
        if pyramid_type != "dyadic":
            raise ValueError(f"pyramid_type: expected 'dyadic' (the only one implemented), got {pyramid_type!r}")
        for name, v in (("min_level", min_level), ("max_level", max_level), ("min_delta", min_delta),
                        ("max_delta", max_delta), ("map_level", map_level), ("gabor_size", gabor_size)):
            if isinstance(v, bool) or int(v) != v or int(v) < 1:
                raise ValueError(f"{name}: expected a positive integer, got {v!r}")
        if max_level < min_level:
            raise ValueError(f"max_level: expected >= min_level ({min_level}), got {max_level}")
        if max_delta < min_delta:
            raise ValueError(f"max_delta: expected >= min_delta ({min_delta}), got {max_delta}")
        if normtype not in NORMTYPES:
            raise ValueError(f"normtype: expected one of {NORMTYPES}, got {normtype!r}")
        if ori_compute_mode != "efficient":
            raise ValueError(f"ori_compute_mode: expected 'efficient', got {ori_compute_mode!r}")
        if exclusion_mask is not None:
            raise ValueError(
                f"exclusion_mask: expected None (no mask; masks are not implemented), got {exclusion_mask!r}"
            )
        if gabor_border not in BORDERS:
            raise ValueError(f"gabor_border: expected one of {BORDERS}, got {gabor_border!r}")
        if not 0.0 <= float(color_threshold) <= 1.0:
            raise ValueError(f"color_threshold: expected a value in [0, 1], got {color_threshold!r}")

        self.feature_names: List[str] = features
        self.use_color = "color" in features
        self.use_intensity = "intensity" in features
        self.use_orientation = "orientation" in features
        self.min_level = int(min_level)
        self.max_level = int(max_level)
        self.min_delta = int(min_delta)
        self.max_delta = int(max_delta)
        self.map_level = int(map_level)
        self.top_level = self.max_level + self.max_delta
        self.min_levels_needed = max(self.map_level, self.min_level + self.min_delta)
        self.normtype = normtype

        self.features = IttiFeatures(
            color=self.use_color, intensity=self.use_intensity or self.use_orientation, color_threshold=color_threshold
        )
        self.n_pyr_cs = 2 * int(self.use_color) + int(self.use_intensity)  # pyramid channels used as sub-channels
        self.i_channel = 2 * int(self.use_color)  # intensity channel of the pyramid
        self.pyramid = DyadicPyramid()
        self.gabor = GaborOrientation(
            orientations, gabor_period, gabor_sigma, gabor_elongation, int(gabor_size), gabor_phases, gabor_border
        )
        self.across_scale = AcrossScaleDifference(
            list(range(self.min_level, self.max_level + 1)), list(range(self.min_delta, self.max_delta + 1))
        )
        self.iterative = IterativeNormalization(num_iter=int(num_iter))
        self.localmax = LocalMaxNormalization()

        # Sub-channel layout: [RG, BY] (colour), [I] (intensity), [O_θ ...] (orientation).
        sub_of: Dict[str, List[int]] = {}
        k = 0
        if self.use_color:
            sub_of["color"] = [0, 1]
            k = 2
        if self.use_intensity:
            sub_of["intensity"] = [k]
            k += 1
        if self.use_orientation:
            sub_of["orientation"] = list(range(k, k + len(orientations)))
            k += len(orientations)
        n_sub = k
        n_feat = len(features)
        group = torch.zeros(n_feat, n_sub, dtype=torch.float64)
        multi: List[int] = []
        scale = []
        for f, name in enumerate(features):
            group[f, sub_of[name]] = 1.0
            if len(sub_of[name]) > 1:
                multi.append(f)
            scale.append((float(weights[f]), float(len(sub_of[name])), float(n_feat)))
        self.n_sub = n_sub
        register_fixed(self, "group", group)
        self.register_buffer("multi_index", torch.tensor(multi, dtype=torch.int64), persistent=False)
        sc = torch.tensor(scale, dtype=torch.float64)  # (n_feat, 3): weight, P_f, n_F
        register_fixed(self, "feature_scale", sc)

    # ------------------------------------------------------------------ checks
    def _check(self, x: Tensor) -> Tuple[Tensor, int]:
        if x.dim() != 4:
            raise ValueError("x: expected a tensor of shape (B, 3, H, W), got shape " + str(list(x.shape)))
        if x.shape[1] != 3:
            raise ValueError(
                "x: expected 3 (RGB) channels in dim 1, got " + str(x.shape[1]) + " (shape " + str(list(x.shape)) + ")"
            )
        if x.shape[0] < 1:
            raise ValueError("x: expected a batch of at least one image, got shape " + str(list(x.shape)))
        if x.dtype == torch.uint8:
            x = x.to(torch.float32) / 255.0
        elif not x.is_floating_point():
            raise TypeError("x: expected dtype float16, bfloat16, float32, float64 or uint8, got " + str(x.dtype))
        else:
            if x.dtype == torch.float16 or x.dtype == torch.bfloat16:
                x = x.to(torch.float32)  # the iterative normalisation does not hold in half precision
        if not is_tracing():  # value checks are data-dependent branches: eager mode only
            lo, hi = torch.aminmax(x)  # one pass; NaN propagates, inf falls outside [0, 1]
            if not (bool(lo >= 0.0) and bool(hi <= 1.0)):
                if not bool(torch.isfinite(x).all()):
                    raise ValueError("x: expected finite values, got NaN or inf")
                raise ValueError(
                    "x: expected values in [0, 1], got range [" + str(float(lo)) + ", " + str(float(hi)) + "]"
                )
        h, w = x.shape[2], x.shape[3]
        n_levels = len(dyadic_sizes(h, w))
        if n_levels < self.min_levels_needed:
            raise ValueError(
                "x: expected an image giving at least " + str(self.min_levels_needed)
                + " pyramid levels (shorter side >= " + str(2 ** (self.min_levels_needed - 1))
                + " px), got " + str(h) + "x" + str(w) + " giving " + str(n_levels)
            )
        return x, n_levels

    # ---------------------------------------------------------------- pipeline
    def _normalize(self, x: Tensor, lo: float, hi: float) -> Tensor:
        if self.normtype == "localmax":
            return self.localmax(x, lo, hi)
        return self.iterative(x, lo, hi)

    def _run(self, x: Tensor, keep: bool) -> Tuple[Tensor, Tensor, Dict[str, Tensor]]:
        x, n_levels = self._check(x)
        stages: Dict[str, Tensor] = {}
        top = min(self.top_level, n_levels)
        sizes = dyadic_sizes(x.shape[2], x.shape[3])
        out_h, out_w = sizes[self.map_level - 1]

        feats = self.features(x)
        pyr = self.pyramid(feats, top)
        levels: List[Tensor] = []
        for lev in range(self.min_level, top + 1):
            parts: List[Tensor] = []
            if self.n_pyr_cs > 0:
                parts.append(pyr[lev - 1][:, 0 : self.n_pyr_cs])
            if self.use_orientation:
                o = self.gabor(pyr[lev - 1][:, self.i_channel : self.i_channel + 1])
                parts.append(o)
            levels.append(torch.cat(parts, dim=1))
        if keep:
            for i, p in enumerate(pyr):
                stages["pyr_L" + str(i + 1)] = p
            for i, p in enumerate(levels):
                stages["sub_L" + str(self.min_level + i)] = p

        fmraw = self.across_scale(levels, self.min_level, n_levels, out_h, out_w)  # (B, S, P, h, w)
        b, s, n_pairs = fmraw.shape[0], fmraw.shape[1], fmraw.shape[2]
        fm = self._normalize(fmraw.reshape(b, s * n_pairs, out_h, out_w), 0.0, 10.0)
        fm = fm.reshape(b, s, n_pairs, out_h, out_w)
        comb = self._normalize(fm.sum(dim=2), 0.0, 0.0)  # (B, S, h, w)

        group = self.group.to(dtype=comb.dtype, device=comb.device)
        raw = torch.einsum("fs,bshw->bfhw", group, comb)
        if self.multi_index.numel() > 0:
            idx = self.multi_index.to(device=comb.device)
            raw = raw.index_copy(1, idx, self._normalize(raw.index_select(1, idx), 0.0, 0.0))
        sc = self.feature_scale.to(dtype=comb.dtype, device=comb.device)
        cm = raw * sc[:, 0].view(1, -1, 1, 1) / sc[:, 1].view(1, -1, 1, 1) / sc[:, 2].view(1, -1, 1, 1)
        pre = cm.sum(dim=1, keepdim=True)
        sal = self._normalize(pre, 0.0, 2.0)
        if keep:
            stages["fmraw"] = fmraw
            stages["fm"] = fm
            stages["comb"] = comb
            stages["salmap_pre"] = pre
        return sal, cm, stages

    repr_keys = ("name", "features", "min_level", "max_level", "min_delta", "max_delta", "map_level", "normtype", "dtype")

    def forward(self, x: Tensor) -> IttiOutput:
        if not torch.jit.is_scripting():
            if isinstance(x, (list, tuple)):
                return run_image_list(self.forward, x)  # type: ignore[return-value]
        sal, cm, _ = self._run(x, False)
        if x.dtype == torch.float16 or x.dtype == torch.bfloat16:
            sal, cm = sal.to(x.dtype), cm.to(x.dtype)
        cons: Dict[str, Tensor] = {}
        for f, name in enumerate(self.feature_names):
            cons[name] = cm[:, f : f + 1]
        return IttiOutput(sal, cons)

    @torch.jit.unused
    def output_shape(self, height: int, width: int, batch: int = 1) -> Tuple[int, int, int, int]:
        """Shape of ``saliency`` (and of each conspicuity map) for (batch, 3, height, width) input.

        Shape inference without data: no tensor is allocated.

        Examples:
            >>> Itti1998().output_shape(240, 320)
            (1, 1, 15, 20)
        """
        h, w = dyadic_sizes(int(height), int(width))[self.map_level - 1]
        return (int(batch), 1, h, w)

    @torch.jit.export
    def stages(self, x: Tensor) -> Dict[str, Tensor]:
        """Intermediate maps for inspection: ``pyr_L<l>`` (feature pyramid, channels [RG, BY, I]),
        ``sub_L<l>`` (sub-channel levels), ``fmraw`` / ``fm`` (B, S, P, h, w), ``comb`` (B, S, h, w),
        ``salmap_pre`` (B, 1, h, w), ``conspicuity`` (B, n_F, h, w) and ``saliency``."""
        sal, cm, st = self._run(x, True)
        st["conspicuity"] = cm
        st["saliency"] = sal
        return st


_CONFIG_KEYS = tuple(p for p in inspect.signature(Itti1998.__init__).parameters if p != "self")


def build_itti1998(**cfg: Any) -> Itti1998:
    """Build :class:`Itti1998` from a config mapping (configs/itti1998.yaml); unknown keys raise ValueError."""
    unknown = [k for k in cfg if k not in _CONFIG_KEYS]
    if unknown:
        raise ValueError(f"itti1998 config: unknown key(s) {unknown}; expected keys from {list(_CONFIG_KEYS)}")
    return Itti1998(**cfg)
