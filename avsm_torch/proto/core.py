"""The proto-object machinery shared by every channel: sections 2-8.2 of ALGORITHM.md.

Sub-channel maps → pyramids → centre-surround (DoG / even Gabor) → CS normalisation → edges →
border ownership → grouping → N → across-scale merge → one conspicuity map per channel. All
sub-channels travel together in the channel dimension; loops run over pyramid levels only.
"""
from __future__ import annotations

from typing import List, NamedTuple, Optional, Sequence, Tuple

import torch
from torch import Tensor, nn

from . import native, pixelwise
from .border_ownership import BorderOwnership, SideTable
from .centre_surround import CentreSurround
from .edges import EdgeEnergy
from ..ops.kernels import dog_kernel, zero_crossing_radius
from .grouping import Grouping
from .level_bank import LevelFilterBank
from .merge import AcrossScaleMerge
from ..ops.normalization import cs_gain, itti_normalize
from .pyramid import HALF_OCTAVE, ImagePyramid
from ..ops.tracing import is_tracing

#: Working-set bound of one border-ownership + grouping pass over a group of sub-channels (bytes).
CHUNK_BYTES = 3 * 2**30
#: Values held per sub-channel and level-1 pixel by such a pass (side table of all levels, one
#: level's accumulated side products, BO responses and grouping temporaries), measured.
WORKING_FLOATS = 60
#: Side products of one block of rows in the pixel-local BO / winner-take-all pass (bytes).
BAND_BYTES = 2**20
#: The same bound for the compiled pass (:mod:`~avsm_torch.proto.pixelwise`), which makes no
#: temporaries: whole levels of ordinary frames in one block.
FUSED_BAND_BYTES = 64 * 2**20

__all__ = ["CHANNELS", "STATIC_CHANNELS", "SubChannelLayout", "ProtoObjectCore", "ProtoObjectMaps", "MAP_SLOTS", "layout_for"]


class SubChannelLayout(NamedTuple):
    """How input maps become sub-channels and sub-channels become channels.

    Attributes:
        dog_maps: input-map index of each DoG sub-channel, in sub-channel order.
        dog_channels: channel index of each DoG sub-channel.
        ori_map: input-map index feeding the orientation sub-channels (-1: no orientation channel).
        ori_channel: channel index of the orientation sub-channels (-1: none).
        n_channels: number of channels.

    Examples:
        >>> layout_for(["intensity", "orientation"])
        SubChannelLayout(dog_maps=[0], dog_channels=[0], ori_map=0, ori_channel=1, n_channels=2)
    """

    dog_maps: List[int]
    dog_channels: List[int]
    ori_map: int
    ori_channel: int
    n_channels: int


#: Channel names of the zoo's models, in the seed paper's order I, C, O, M, A.
CHANNELS = ("intensity", "color", "orientation", "motion", "audio")
#: The static channels of Russell et al. (2014): I, C, O.
STATIC_CHANNELS = CHANNELS[:3]

# Input-map slots of the zoo's models: 0 = I, 1..4 = RG, GR, BY, YB, 5 = motion, 6 = audio.
MAP_SLOTS = {"intensity": [0], "color": [1, 2, 3, 4], "motion": [5], "audio": [6]}


def layout_for(channels: Sequence[str]) -> SubChannelLayout:
    """Layout of named channels over the standard input-map slots (:data:`MAP_SLOTS`).

    Every channel but "orientation" is a group of DoG sub-channels; "orientation" makes the four
    Gabor sub-channels of the intensity map (slot 0).
    """
    dog_maps: List[int] = []
    dog_channels: List[int] = []
    ori_channel = -1
    for i, c in enumerate(channels):
        if c == "orientation":
            ori_channel = i
        elif c in MAP_SLOTS:
            dog_maps.extend(MAP_SLOTS[c])
            dog_channels.extend([i] * len(MAP_SLOTS[c]))
        else:
            raise ValueError(f"channels: unknown channel {c!r}; expected names from {CHANNELS}")
    return SubChannelLayout(dog_maps, dog_channels, 0 if ori_channel >= 0 else -1, ori_channel, len(channels))


class ProtoObjectMaps(NamedTuple):
    """Output of :class:`ProtoObjectCore`.

    Attributes:
        conspicuity: (B, n_channels, H_c, W_c) CM_X at the collapse level.
        grouping: per level k, (B, n_channels, H_k, W_k) = Σ_sub N(G^k_sub) per channel.
    """

    conspicuity: Tensor
    grouping: List[Tensor]


class ProtoObjectCore(nn.Module):
    """Conspicuity maps of several channels from their sub-channel input maps.

    Args:
        layout: a :class:`SubChannelLayout`.
        orientations_deg: edge / orientation angles (0, 45, 90, 135).
        levels, factor: pyramid depth and factor (10, :data:`~avsm_torch.proto.pyramid.HALF_OCTAVE`).
        resize_boundary, resize_variant, resize_antialias: the pyramid's resampling (mirror, matlab, True).
        cs_*: DoG parameters; edge_*: edge Gabor; ori_*: orientation-CS Gabor; gabor_nstds.
        norm_m: Itti range M (10).
        bo_*: border-ownership parameters; group_w_b: grouping inhibition; collapse_level (8).

    Shape:
        - Input: (B, U, H, W) input maps (U >= every index used by ``layout``).
        - Output: :class:`ProtoObjectMaps`.

    Examples:
        >>> import torch
        >>> core = ProtoObjectCore(layout_for(["intensity", "color"]))
        >>> out = core(torch.rand(1, 5, 64, 64))
        >>> out.conspicuity.shape, len(out.grouping)
        (torch.Size([1, 2, 8, 8]), 10)
    """

    def __init__(
        self,
        layout: SubChannelLayout,
        orientations_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        levels: int = 10,
        factor: float = HALF_OCTAVE,
        resize_boundary: str = "mirror",
        resize_variant: str = "matlab",
        resize_antialias: bool = True,
        cs_zero_cross_radius: float = 2.0,
        cs_surround_ratio: float = 3.0,
        cs_halfsize_factor: float = 3.0,
        edge_lambda: float = 4.0,
        edge_sigma_factor: float = 0.56,
        edge_gamma: float = 0.5,
        gabor_nstds: float = 2.0,
        ori_lambda: float = 8.0,
        ori_sigma_factor: float = 0.4,
        ori_gamma: float = 0.8,
        norm_m: float = 10.0,
        bo_vm_halfsize_factor: float = 3.0,
        bo_scale_weight_base: float = 0.5,
        bo_alpha: float = 1.0,
        bo_w_opp: float = 1.0,
        group_w_b: float = 1.0,
        collapse_level: int = 8,
    ) -> None:
        super().__init__()
        if collapse_level > levels:
            raise ValueError(f"collapse_level: expected <= levels={levels}, got {collapse_level}")
        if len(layout.dog_maps) != len(layout.dog_channels):
            raise ValueError("layout: dog_maps and dog_channels must have the same length")
        r0 = float(zero_crossing_radius(dog_kernel(cs_zero_cross_radius, cs_surround_ratio, cs_halfsize_factor)))
        # Only the input maps some sub-channel uses are processed; indices are remapped to them.
        n_ori = len(orientations_deg) if layout.ori_map >= 0 else 0
        used = sorted(set(list(layout.dog_maps) + ([layout.ori_map] if n_ori > 0 else [])))
        if len(used) == 0:
            raise ValueError("layout: expected at least one sub-channel, got none")
        pos = {m: i for i, m in enumerate(used)}
        self.pyramid = ImagePyramid(levels, factor, resize_boundary, resize_variant, resize_antialias)
        self.cs = CentreSurround(
            [pos[m] for m in layout.dog_maps],
            pos[layout.ori_map] if n_ori > 0 else -1,
            orientations_deg,
            cs_zero_cross_radius,
            cs_surround_ratio,
            cs_halfsize_factor,
            ori_lambda,
            ori_sigma_factor,
            ori_gamma,
            gabor_nstds,
        )
        self.edges = EdgeEnergy(orientations_deg, edge_lambda, edge_sigma_factor, edge_gamma, gabor_nstds)
        self.level_bank = LevelFilterBank(self.cs, self.edges)
        self.bo = BorderOwnership(orientations_deg, r0, r0, bo_vm_halfsize_factor, bo_scale_weight_base, bo_alpha, bo_w_opp)
        self.grouping = Grouping(orientations_deg, r0, r0, bo_vm_halfsize_factor, group_w_b)
        self.merge = AcrossScaleMerge(collapse_level)
        sources = [pos[m] for m in layout.dog_maps] + ([pos[layout.ori_map]] * n_ori if n_ori > 0 else [])
        channels = list(layout.dog_channels) + [layout.ori_channel] * n_ori
        self.register_buffer("used_maps", torch.tensor(used, dtype=torch.long), persistent=False)
        self.register_buffer("sub_source", torch.tensor(sources, dtype=torch.long), persistent=False)
        self.register_buffer("sub_channel", torch.tensor(channels, dtype=torch.long), persistent=False)
        self.n_channels = int(layout.n_channels)
        self.n_inputs = max(used) + 1
        self.norm_m = float(norm_m)
        self.r0 = r0
        self.chunk_bytes = CHUNK_BYTES
        self.working_floats = WORKING_FLOATS
        self.band_bytes = BAND_BYTES
        self.fused_band_bytes = FUSED_BAND_BYTES
        #: run the pixel-local chains through their compiled forms (set by ``compile=True``)
        self.fused = False
        #: run them through the native kernels (:mod:`~avsm_torch.proto.native`) where they apply
        self.native = native.available()
        if self.native:
            native.warm_up()  # numba's import and cache load here, not in the first frame

    def subchannels_per_pass(self, level1: Tensor) -> int:
        """How many sub-channels one pass of border ownership and grouping takes, so that its
        working set (≈ ``WORKING_FLOATS`` values per sub-channel and level-1 pixel) stays within
        ``chunk_bytes``; all of them on frames up to a few megapixels in float32."""
        n_sub = level1.shape[1]
        per_sub = self.working_floats * level1.element_size() * level1.shape[0] * level1.shape[2] * level1.shape[3]
        return max(1, min(n_sub, int(self.chunk_bytes // max(per_sub, 1))))

    def band_rows(self, n_sub: int, edge: Tensor) -> int:
        """Rows per block of the pixel-local BO and winner-take-all pass on a level: its side
        products (2·n_orient planes per sub-channel) stay within ``band_bytes``."""
        per_row = edge.shape[0] * n_sub * 2 * edge.shape[2] * edge.shape[-1] * edge.element_size()
        return max(8, int(self.band_bytes // max(per_row, 1)))

    @torch.jit.unused
    def _fused_here(self) -> bool:
        """The compiled chains run in eager calls of a ``compile=True`` model (default w_opp),
        never inside a captured graph (export, ONNX)."""
        return self.fused and self.bo.fast and not is_tracing()

    @torch.jit.unused
    def _native_here(self, edge: Tensor) -> bool:
        """The native kernels run in eager CPU calls without autograd (default w_opp), never
        inside a captured graph; they precede the compiled chains, being faster."""
        if not (self.native and self.bo.fast) or is_tracing() or edge.device.type != "cpu":
            return False
        if edge.dtype not in (torch.float32, torch.float64):
            return False
        return not (torch.is_grad_enabled() and edge.requires_grad)

    @torch.jit.unused
    def _native_gain(self, s: Tensor) -> Tensor:
        """κ of N₁ through :func:`~avsm_torch.proto.native.cs_gain` (the same bits)."""
        return native.cs_gain(s, self.norm_m)

    @torch.jit.unused
    def _native_norm(self, g: Tensor) -> Tensor:
        """N through :func:`~avsm_torch.proto.native.itti_normalize` (the same bits)."""
        return native.itti_normalize(g, self.norm_m)

    @torch.jit.unused
    def _level_native(self, side: SideTable, k: int, edge: Tensor, source: Tensor) -> Tensor:
        """Grouping G of level k, (B, S, H_k, W_k), through the native kernels: the same bits as
        the eager blocks."""
        sizes = side.sizes
        h_k, w_k = sizes[k][0], sizes[k][1]
        split = side.first.numel() > 0  # the first level held apart, plane-major
        first: Optional[Tensor] = side.first if split and k == 0 else None
        if k < len(sizes) - 1:
            bag = self.bo._bag_index_split(sizes, k, edge.device) if split else self.bo._bag_index(sizes, k, edge.device)
            start = 0
        else:
            bag = torch.empty(h_k * w_k, 0, dtype=torch.int32)
            start = side.table.shape[0] - h_k * w_k
        with torch.autograd.profiler.record_function("avsm.border_ownership"):
            idx, dw, bpw, bmw, c = native.bo_winners(
                side.table, bag, start, w_k, edge, source, side.lead[:2], self.bo.n_orient, self.bo.alpha, first
            )
        with torch.autograd.profiler.record_function("avsm.grouping"):
            return self.grouping.group_fused(idx, dw, bpw, bmw, c, native.grouping_planes, native.band_input)

    @torch.jit.unused
    def _level_fused(self, table: Tensor, sizes: List[List[int]], lead_: List[int], k: int, edge: Tensor, source: Tensor) -> Tensor:
        """Grouping G of level k, (B, S, H_k, W_k), through the compiled pixel-local chains
        (:mod:`~avsm_torch.proto.pixelwise`) from the fields of the side table: the same
        values as the eager blocks."""
        side = SideTable(table, sizes, lead_, torch.empty(0, dtype=table.dtype))
        fns = pixelwise.compiled()
        b, s = side.lead[0], side.lead[1]
        n = self.bo.n_orient
        h_k, w_k = edge.shape[-2], edge.shape[-1]
        per_row = b * s * 2 * n * w_k * edge.element_size()
        rows = max(8, int(self.fused_band_bytes // max(per_row, 1)))
        lead = [b, s, 1, h_k, w_k]
        if rows >= h_k:
            with torch.autograd.profiler.record_function("avsm.border_ownership"):
                acc = self.bo.cross_scale_pixels(side, k)
                idx, dw, bpw, bmw, c = fns["bo_winners"](acc, edge, source, [b, s], n, self.bo.alpha)
        else:
            idx = torch.empty(lead, dtype=torch.long, device=edge.device)
            dw = torch.empty(lead, dtype=edge.dtype, device=edge.device)
            bpw = torch.empty_like(dw)
            bmw = torch.empty_like(dw)
            c = torch.zeros(b * s, 2 * n, dtype=edge.dtype, device=edge.device)
            for r0 in range(0, h_k, rows):
                r1 = min(h_k, r0 + rows)
                with torch.autograd.profiler.record_function("avsm.border_ownership"):
                    acc = self.bo.cross_scale_pixels(side, k, r0, r1)
                    i_b, d_b, p_b, m_b, c_b = fns["bo_winners"](acc, edge[..., r0:r1, :], source, [b, s], n, self.bo.alpha)
                idx[..., r0:r1, :] = i_b
                dw[..., r0:r1, :] = d_b
                bpw[..., r0:r1, :] = p_b
                bmw[..., r0:r1, :] = m_b
                c = torch.maximum(c, c_b)
        with torch.autograd.profiler.record_function("avsm.grouping"):
            return self.grouping.group_fused(idx, dw, bpw, bmw, c, fns["grouping_planes"])

    def forward(self, maps: Tensor) -> ProtoObjectMaps:
        # Every stage from a map F to N(G^k) is invariant to F -> F + b (zero-sum kernels,
        # resampling weights summing to 1, replicate padding). Removing each map's minimum
        # changes nothing analytically but makes a constant map exactly zero, so a uniform
        # frame or a silent audio map yields exactly zero instead of amplified rounding noise.
        if maps.dim() != 4 or maps.shape[1] < self.n_inputs:
            raise ValueError(
                "maps: expected (B, U, H, W) with U >= " + str(self.n_inputs) + ", got shape " + str(list(maps.shape))
            )
        maps = maps.index_select(1, self.used_maps)
        maps = maps - maps.amin(dim=(-2, -1), keepdim=True)
        with torch.autograd.profiler.record_function("avsm.pyramid"):
            pyr = self.pyramid(maps)
        # Level by level, each intermediate is dropped as soon as the next stage has used it.
        released = torch.empty(0, dtype=maps.dtype, device=maps.device)  # takes a freed slot's place
        cs: List[Tensor] = []
        edges: List[Tensor] = []
        for i in range(len(pyr)):
            with torch.autograd.profiler.record_function("avsm.cs_and_edges"):
                s, c = self.level_bank(pyr[i])
            pyr[i] = released
            cs.append(s)
            edges.append(c)  # per input map; sub-channels share their map's edges
        per_level: List[Tensor] = []
        for s in cs:
            per_level.append(torch.zeros(s.shape[0], self.n_channels, s.shape[2], s.shape[3], dtype=s.dtype, device=s.device))
        # From here on every sub-channel is independent of the others, so on large frames they
        # run in groups whose working set (the cross-scale side table and one level's border
        # ownership and grouping) fits in ``chunk_bytes``; on ordinary frames in one group.
        n_sub = cs[0].shape[1]
        step = self.subchannels_per_pass(cs[0])
        spare: Optional[Tensor] = None  # the last pass's side table, whose memory the next reuses
        native_here = False  # the native kernels for the pixel-local chains and normalisations
        if not torch.jit.is_scripting():
            native_here = self._native_here(edges[0])
        for s0 in range(0, n_sub, step):
            s1 = min(n_sub, s0 + step)
            # N₁ of each level: L = κ·[S]₊, D = κ·[−S]₊; border ownership forms its input
            # planes L ∓ D straight from S and κ (the same bits, no L and D in memory)
            part: List[Tensor] = []
            gain: List[Tensor] = []
            for s in cs:
                with torch.autograd.profiler.record_function("avsm.cs_normalization"):
                    part.append(s[:, s0:s1])
                    if not torch.jit.is_scripting():  # TorchScript compiles only the torch path
                        if native_here:
                            gain.append(self._native_gain(part[-1]))  # per sub-channel
                    if len(gain) < len(part):
                        gain.append(cs_gain(part[-1], self.norm_m))
            with torch.autograd.profiler.record_function("avsm.border_ownership"):
                side = self.bo.side_table(part, part, spare, gain, native_here)
            part.clear()
            gain.clear()
            source = self.sub_source[s0:s1]
            channel = self.sub_channel[s0:s1]
            for k in range(len(edges)):
                h_k, w_k = edges[k].shape[-2], edges[k].shape[-1]
                rows = self.band_rows(s1 - s0, edges[k])
                if not torch.jit.is_scripting():  # TorchScript compiles only the eager path
                    if native_here or self._fused_here():
                        if native_here:
                            g = self._level_native(side, k, edges[k], source)
                        else:
                            g = self._level_fused(side.table, side.sizes, side.lead, k, edges[k], source)
                        with torch.autograd.profiler.record_function("avsm.normalization"):
                            g = self._native_norm(g) if native_here else itti_normalize(g, self.norm_m)  # eager only
                            per_level[k] = per_level[k].index_add(1, channel, g)
                        continue
                if rows >= h_k:
                    with torch.autograd.profiler.record_function("avsm.border_ownership"):
                        bp, bm = self.bo(side, k, edges[k].index_select(1, source))
                    with torch.autograd.profiler.record_function("avsm.grouping"):
                        idx, dw, bpw, bmw = self.grouping.winners(bp, bm)
                else:
                    # BO responses and the winner-take-all are pixel-local: computed a block of
                    # rows at a time, so that their chain of elementwise passes runs in cache
                    lead = [edges[k].shape[0], s1 - s0, 1, h_k, w_k]
                    idx = torch.empty(lead, dtype=torch.long, device=edges[k].device)
                    dw = torch.empty(lead, dtype=edges[k].dtype, device=edges[k].device)
                    bpw = torch.empty_like(dw)
                    bmw = torch.empty_like(dw)
                    for r0 in range(0, h_k, rows):
                        r1 = min(h_k, r0 + rows)
                        with torch.autograd.profiler.record_function("avsm.border_ownership"):
                            bp, bm = self.bo(side, k, edges[k][..., r0:r1, :].index_select(1, source), r0)
                        with torch.autograd.profiler.record_function("avsm.grouping"):
                            i_b, d_b, p_b, m_b = self.grouping.winners(bp, bm)
                            idx[..., r0:r1, :] = i_b
                            dw[..., r0:r1, :] = d_b
                            bpw[..., r0:r1, :] = p_b
                            bmw[..., r0:r1, :] = m_b
                with torch.autograd.profiler.record_function("avsm.grouping"):
                    g = self.grouping.group(idx, dw, bpw, bmw)
                with torch.autograd.profiler.record_function("avsm.normalization"):
                    g = itti_normalize(g, self.norm_m)
                    per_level[k] = per_level[k].index_add(1, channel, g)
            spare = side.table
        cs.clear()
        edges.clear()
        with torch.autograd.profiler.record_function("avsm.merge"):
            cm = self.merge(per_level)
        return ProtoObjectMaps(cm, per_level)
