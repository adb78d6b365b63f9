"""Russell et al. (2014) proto-object saliency: channels I, C, O and the reference combination."""
from __future__ import annotations

from typing import Dict, List, NamedTuple, Sequence, Tuple

import torch
from torch import Tensor, nn

from ..proto.features import FeatureExtractor, check_frame
from ..ops.normalization import itti_normalize
from ..proto.core import STATIC_CHANNELS, ProtoObjectCore, layout_for
from ..precision import FixedPrecision, compute_dtype
from .checks import check_finite_maps, check_span, checks_enabled
from ..proto.pyramid import pyramid_sizes
from .batching import run_image_list
from .configured import ConfiguredModel

__all__ = ["SaliencyOutput", "Russell2014"]


class SaliencyOutput(NamedTuple):
    """Output of the static proto-object model.

    Attributes:
        saliency: (B, 1, h, w) final map at the collapse level, on the reference's scale.
        conspicuity: channel name → (B, 1, h, w) channel term; the terms sum to ``saliency``.
        grouping: per level, (B, n_channels, H_k, W_k) normalised grouping activity per channel.

    Examples:
        >>> import torch, avsm_torch
        >>> out = avsm_torch.create_model("russell2014")(torch.rand(1, 3, 64, 64))
        >>> bool(torch.allclose(sum(out.conspicuity.values()), out.saliency))
        True
    """

    saliency: Tensor
    conspicuity: Dict[str, Tensor]
    grouping: List[Tensor]


class Russell2014(FixedPrecision, ConfiguredModel):
    """The reference static model: S_ref = w · Σ_X N(CM_X) over intensity, colour, orientation.

    Args:
        lum_mask_frac: colour luminance mask fraction (0.1).
        reference_weight: the hard-coded 1/3 of the reference combination.
        min_size: smallest accepted input side (3: every half-octave level is then >= 3×3).
        **core: parameters of :class:`~avsm_torch.proto.core.ProtoObjectCore`.

    Shape:
        - Input: (B, 3, H, W), float (any range; global min-max normalised) or uint8.
        - Output: :class:`SaliencyOutput` with maps of the collapse level's size
          (:meth:`output_shape` gives it without running the model).
        - Input may also be a list of (3, H_i, W_i) images of any sizes: the output is then a list
          with, for each image, the output of the model on that image alone (batch dimension 1).
        - Output: :class:`SaliencyOutput` with maps of the collapse level's size, in the module's
          dtype (float16/bfloat16 modules compute in float32 and return half maps;
          :mod:`avsm_torch.precision`).

    Raises:
        ValueError: a bad input (shape, NaN/inf, a value range whose min-max normalisation would
            overflow) or, in eager mode, maps that came out non-finite (naming the channel).

    Examples:
        >>> m = Russell2014()
        >>> out = m(torch.rand(1, 3, 64, 64))
        >>> out.saliency.shape
        torch.Size([1, 1, 8, 8])
    """

    def __init__(
        self,
        channels: Sequence[str] = STATIC_CHANNELS,
        lum_mask_frac: float = 0.1,
        reference_weight: float = 1.0 / 3.0,
        min_size: int = 3,
        **core,
    ) -> None:
        super().__init__()
        channels = tuple(channels)
        for c in channels:
            if c not in STATIC_CHANNELS:
                raise ValueError(f"channels: expected names from {STATIC_CHANNELS}, got {c!r}")
        if len(channels) == 0:
            raise ValueError("channels: expected at least one channel, got none")
        layout = layout_for(channels)  # input maps: I, RG, GR, BY, YB
        self.features = FeatureExtractor(lum_mask_frac)
        self.core = ProtoObjectCore(layout, **core)
        self.channels: List[str] = list(channels)
        self.reference_weight = float(reference_weight)
        self.min_size = int(min_size)
        self.register_buffer("_dtype_probe", torch.zeros(0), persistent=False)

    repr_keys = ("name", "channels", "pyramid.levels", "merge.collapse_level", "dtype")

    def forward(self, x: Tensor) -> SaliencyOutput:
        if not torch.jit.is_scripting():
            if isinstance(x, (list, tuple)):
                return run_image_list(self.forward, x)  # type: ignore[return-value]
            if not isinstance(x, torch.Tensor):
                raise TypeError(f"x: expected a torch.Tensor (B, 3, H, W), got {type(x).__name__}")
        check_frame(x, "x")
        if x.shape[2] < self.min_size or x.shape[3] < self.min_size:
            raise ValueError(
                f"x: expected height and width >= {self.min_size} for the pyramid, got {x.shape[2]}x{x.shape[3]}"
            )
        out_dtype = self._dtype_probe.dtype
        dtype = compute_dtype(out_dtype)
        if checks_enabled():
            check_span(x, "x", dtype)
        with torch.autograd.profiler.record_function("avsm.features"):
            inten, color = self.features(x, dtype)
        maps = torch.cat([inten, color], dim=1)
        po = self.core(maps)
        terms = self.reference_weight * itti_normalize(po.conspicuity, self.core.norm_m)
        if checks_enabled():
            check_finite_maps("russell2014", terms, self.channels, {})
        terms = terms.to(out_dtype)
        cons: Dict[str, Tensor] = {}
        for i, name in enumerate(self.channels):
            cons[name] = terms[:, i : i + 1]
        grouping = [g.to(out_dtype) for g in po.grouping]
        return SaliencyOutput(terms.sum(dim=1, keepdim=True), cons, grouping)

    @torch.jit.unused
    def output_shape(self, height: int, width: int, batch: int = 1) -> Tuple[int, int, int, int]:
        """Shape of ``saliency`` (and of each conspicuity map) for (batch, 3, height, width) input.

        Shape inference without data: no tensor is allocated.

        Examples:
            >>> Russell2014().output_shape(480, 640)
            (1, 1, 44, 58)
        """
        return core_output_shape(self.core, height, width, batch)


def core_output_shape(core: ProtoObjectCore, height: int, width: int, batch: int = 1) -> Tuple[int, int, int, int]:
    """(batch, 1, h, w): the collapse-level size of a proto-object core's pyramid for height × width frames."""
    h, w = pyramid_sizes(int(height), int(width), core.pyramid.levels, core.pyramid.factor)[core.merge.collapse_level - 1]
    return (int(batch), 1, h, w)
