"""AVSMNet: the proto-object audio-visual saliency model of the seed paper.

Channels I, C, O (Russell et al. 2014), M (optical-flow magnitude) and A (SH-beamformed loudness
registered to the panorama) all run through the same proto-object core: M and A are extra DoG
sub-channels in the channel dimension, not a separate loop. The conspicuity maps are fused into
VSM, ASM and AVSM1-3 (:mod:`avsm_torch.models.fusion`).
"""
from __future__ import annotations

from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import torch
from torch import Tensor, nn

from ..audio import ArrayGeometry, AudioBeamformer, SphereToImage, SphericalArrayEncoder
from ..proto.features import FeatureExtractor, check_frame
from .fusion import OUTPUTS, VISUAL, SeedFusion
from ..flow.frames import to_unit_range
from ..flow.motion import LAST_FRAME_OPTIONS, MotionMagnitude
from ..proto.core import CHANNELS, ProtoObjectCore, layout_for
from ..proto.pyramid import HALF_OCTAVE, to_frame
from ..ops.normalization import lin_rescale
from ..ops.resize import resize_to
from ..precision import FixedPrecision, compute_dtype
from .checks import check_finite_maps, check_magnitude, check_span, checks_enabled
from ..ops.tracing import is_tracing
from .batching import run_image_list
from .configured import ConfiguredModel
from .russell import core_output_shape

__all__ = ["AVSMOutput", "AVSMNet", "upsample_to_frame", "OUTPUTS"]


class AVSMOutput(NamedTuple):
    """Output of :class:`AVSMNet`; every map is (B, 1, h, w) at the collapse level (8).

    Attributes:
        saliency: the map the model is configured to return (one of the five below).
        conspicuity: channel name → R-ready conspicuity map CM_X (raw scale).
        vsm, asm, avsm1, avsm2, avsm3: the seed's saliency maps, in [0, 1].
        grouping: per level k, (B, n_channels, H_k, W_k) normalised grouping activity.
        motion: (B, 1, H, W) flow magnitude used for the motion channel (zeros if absent).
        audio: (B, 1, H, W) loudness map registered to the frame (zeros if absent).

    Examples:
        >>> import torch, avsm_torch
        >>> out = avsm_torch.create_model("vsm")(torch.rand(1, 3, 48, 64))
        >>> out.saliency is out.vsm, out.motion.shape
        (True, torch.Size([1, 1, 48, 64]))
    """

    saliency: Tensor
    conspicuity: Dict[str, Tensor]
    vsm: Tensor
    asm: Tensor
    avsm1: Tensor
    avsm2: Tensor
    avsm3: Tensor
    grouping: List[Tensor]
    motion: Tensor
    audio: Tensor


def upsample_to_frame(
    m: Tensor,
    size: Tuple[int, int],
    clip: bool = True,
    registration: str = "pyramid",
    factor: float = HALF_OCTAVE,
    rescale: Union[str, bool] = "auto",
) -> Tensor:
    """Upsample a level-8 map (…, h, w) to the frame size ``(H, W)`` (MATLAB-exact cubic), for display.

    Args:
        m: the map, (B, 1, h, w) or any (…, h, w).
        size: the frame's (H, W).
        clip: limit the result to [0, 1] (cubic overshoot; for display, ALGORITHM.md §10).
        registration: ``"pyramid"`` (default) places each level-8 cell where the pyramid put it
            (:func:`~avsm_torch.proto.pyramid.to_frame`: centre (i + ½)/factor⁷ in frame pixels);
            ``"size"`` is ALGORITHM.md §10's literal size form of Z, which stretches the level-8
            grid over the frame and so shifts salient regions towards the top-left corner (the
            coarse levels overhang the frame because of the ceiling in the level sizes).
        factor: the pyramid factor of the model that made the map.
        rescale: ``"auto"`` (default): a map whose values leave [0, 1] (``russell2014``'s and
            ``itti1998``'s raw-scale maps, a conspicuity map) is first min-max rescaled to [0, 1]
            per map (R, ALGORITHM.md §0.4); maps already in [0, 1] (VSM, AVSM1–3) are left as
            they are. ``True``: always rescale; ``False``: never (with ``clip`` a raw-scale map then
            saturates at 1).

    Returns:
        (…, H, W) in the map's dtype.

    With single disks of radius 3–20 % of the frame height, russell2014's peak lands on average
    2.4 % of the height from the disk centre with the pyramid registration and 6.4 % with the
    size form at 256×512 (1.9 vs 4.0 % at 480×640). Fine levels enter level 8 through the size
    form of the merge, so on small frames (< 256 rows) small objects sit up to one level-8 cell
    towards the top-left of their contour.

    Examples:
        >>> import torch, avsm_torch
        >>> m = avsm_torch.create_model("russell2014")
        >>> sal = m(torch.rand(1, 3, 120, 160)).saliency          # raw scale, peak >> 1
        >>> up = upsample_to_frame(sal, (120, 160))                # rescaled to [0, 1] first
        >>> up.shape, bool(up.max() <= 1.0), bool((up == 1.0).float().mean() < 0.05)
        (torch.Size([1, 1, 120, 160]), True, True)
    """
    if rescale == "auto":
        lo = m.amin(dim=(-2, -1), keepdim=True)
        hi = m.amax(dim=(-2, -1), keepdim=True)
        outside = (lo < 0.0) | (hi > 1.0)
        m = torch.where(outside, lin_rescale(m, 0.0, 1.0), m)
    elif rescale is True:
        m = lin_rescale(m, 0.0, 1.0)
    elif rescale is not False:
        raise ValueError(f"rescale: expected 'auto', True or False, got {rescale!r}")
    if registration == "pyramid":
        y = to_frame(m, size, factor)
    elif registration == "size":
        y = resize_to(m, size)
    else:
        raise ValueError(f"registration: expected 'pyramid' or 'size', got {registration!r}")
    return y.clamp(0.0, 1.0) if clip else y


def _check_real(x: Tensor, name: str) -> None:
    """A ``TypeError`` naming ``name`` for a complex or boolean tensor (its imaginary part would be dropped)."""
    if x.is_complex() or x.dtype == torch.bool:
        raise TypeError(name + ": expected a real (floating-point or integer) tensor, got dtype " + str(x.dtype))


class AVSMNet(FixedPrecision, ConfiguredModel):
    """Audio-visual saliency: frames + next frame (or flow) + spatial audio → VSM/ASM/AVSM1-3.

    Args:
        channels: subset of ("intensity", "color", "orientation", "motion", "audio").
        output: which map ``saliency`` returns: "vsm", "asm", "avsm1", "avsm2" or "avsm3".
        vsm_weights, avsm1_weights, avsm2_weights, avsm3_rescale, final_rescale, conspicuity_norm_before_rescale, absent: fusion
            options (:class:`~avsm_torch.models.fusion.SeedFusion`).
        lum_mask_frac: colour luminance mask (0.1).
        flow_backend: motion backend ("torch" default, scriptable; "opencv-dis",
            "opencv-farneback", "raft" run outside the graph).
        flow_options: extra keyword arguments of the motion backend.
        audio_fs: sample rate of the audio frames (44100).
        audio_band: beamforming band in Hz ((300, 6500)).
        audio_beam: "pwd" (default), "maxre" or "cardioid".
        audio_grid: (n_el, n_az) sphere grid ((64, 128)).
        audio_azimuth_origin: φ₀ of the grid (0).
        audio_max_order: highest SH order accepted (7); the order of a call is taken from the
            channel count of ``audio``.
        array: microphone array for ``mics`` input: an :class:`ArrayGeometry`, a preset name
            ("visisonics64", "em32"), or None (no microphone input).
        array_order: SH order of the array encoder (default: the largest the array supports,
            capped at ``audio_max_order``).
        radial_filter, max_gain_db: encoder radial filter options.
        projection: "equirectangular" (default) or "mercator": how the frame maps to the sphere.
        yaw, azimuth_direction, mercator_lat_top: panorama registration (AUDIO.md §7).
        frame_size: (H, W) to prebuild the sphere→frame warp (needed under TorchScript); in
            eager mode warps are built and cached for each new frame size.
        last_frame: how :class:`~avsm_torch.models.stream.AVSMStream` gives the last frame of a
            sequence its motion by default: "reuse" (the flow t−1 → t) or "zero".
        **core: parameters of :class:`~avsm_torch.proto.core.ProtoObjectCore`.

    Shape:
        - frame, next_frame: (B, 3, H, W) float (any range) or uint8. The features normalise each
          frame by its own min-max; the motion backend gets the pair as it is when it is uint8 or
          in [0, 1], and otherwise mapped jointly to [0, 1] (:func:`~avsm_torch.flow.frames.to_unit_range`).
        - flow: (B, 2, H, W) optical flow (pixels), instead of ``next_frame``.
        - motion_map: (B, 1, H, W) ready flow magnitude, instead of either.
        - No motion input: the motion map is zero (a still frame); no audio input: the
          audio channel is absent (see :class:`~avsm_torch.models.fusion.SeedFusion`).
        - audio: (B, (N+1)², T) ambiX (ACN/SN3D) frames; mics: (B, M, T) microphone frames;
          audio_map: (B, 1, n_el, n_az) ready sphere map.
        - Output: :class:`AVSMOutput` (:meth:`output_shape` gives the maps' size without running).
        - ``frame`` may also be a list of (3, H_i, W_i) images of any sizes, with every other
          input given as a list of per-image tensors (no batch dimension) or not at all: the
          output is then a list with, for each image, the model's output on it alone (batch 1).

    Examples:
        >>> import torch
        >>> m = AVSMNet(output="avsm1")
        >>> frame, nxt = torch.rand(1, 3, 48, 64), torch.rand(1, 3, 48, 64)
        >>> out = m(frame, next_frame=nxt, audio=0.01 * torch.randn(1, 4, 441))   # first-order ambiX
        >>> out.avsm1.shape, sorted(out.conspicuity)
        (torch.Size([1, 1, 6, 8]), ['audio', 'color', 'intensity', 'motion', 'orientation'])
    """

    def __init__(
        self,
        channels: Sequence[str] = CHANNELS,
        output: str = "avsm1",
        vsm_weights: Optional[Dict[str, float]] = None,
        avsm1_weights: Optional[Dict[str, float]] = None,
        avsm2_weights: Optional[Dict[str, float]] = None,
        avsm3_rescale: bool = True,
        final_rescale: bool = False,
        conspicuity_norm_before_rescale: bool = False,
        absent: str = "renormalize",
        lum_mask_frac: float = 0.1,
        flow_backend: str = "torch",
        flow_options: Optional[Dict[str, object]] = None,
        audio_fs: float = 44100.0,
        audio_band: Tuple[float, float] = (300.0, 6500.0),
        audio_beam: str = "pwd",
        audio_grid: Tuple[int, int] = (64, 128),
        audio_azimuth_origin: float = 0.0,
        audio_max_order: int = 7,
        array: object = None,
        array_order: Optional[int] = None,
        radial_filter: str = "softlimit",
        max_gain_db: float = 20.0,
        projection: str = "equirectangular",
        yaw: float = 0.0,
        azimuth_direction: str = "left",
        mercator_lat_top: Optional[float] = None,
        frame_size: Optional[Tuple[int, int]] = None,
        last_frame: str = "reuse",
        **core,
    ) -> None:
        super().__init__()
        channels = tuple(channels)
        if len(channels) == 0 or any(c not in CHANNELS for c in channels):
            raise ValueError(f"channels: expected a non-empty subset of {CHANNELS}, got {channels}")
        if len(set(channels)) != len(channels):
            raise ValueError(f"channels: expected distinct names, got {channels}")
        if output not in OUTPUTS:
            raise ValueError(f"output: expected one of {OUTPUTS}, got {output!r}")
        self.channels: List[str] = list(channels)
        self.output = output
        layout = layout_for(channels)  # input maps: I, RG, GR, BY, YB, motion, audio
        self.features = FeatureExtractor(lum_mask_frac)
        self.core = ProtoObjectCore(layout, **core)
        self.fusion = SeedFusion(
            self.channels,
            vsm_weights if vsm_weights is not None else {c: 0.25 for c in VISUAL},
            avsm1_weights if avsm1_weights is not None else {c: 0.2 for c in CHANNELS},
            avsm2_weights if avsm2_weights is not None else {"vsm": 0.5, "audio": 0.5},
            avsm3_rescale,
            final_rescale,
            conspicuity_norm_before_rescale,
            absent,
            self.core.norm_m,
        )
        self.use_motion = "motion" in channels
        self.use_audio = "audio" in channels
        self.flow_backend = flow_backend
        if last_frame not in LAST_FRAME_OPTIONS:
            raise ValueError(f"last_frame: expected one of {LAST_FRAME_OPTIONS}, got {last_frame!r}")
        self.last_frame = last_frame
        self.motion = MotionMagnitude(backend=flow_backend, **(flow_options or {}))
        # One beamformer per SH order: the order of a call is read from the channel count.
        if audio_max_order < 1:
            raise ValueError(f"audio_max_order: expected >= 1, got {audio_max_order}")
        n_el, n_az = int(audio_grid[0]), int(audio_grid[1])
        self.beamformers = nn.ModuleList(
            [
                AudioBeamformer(
                    order=n, fs=audio_fs, n_az=n_az, n_el=n_el, band=tuple(audio_band), beam=audio_beam,
                    azimuth_origin=audio_azimuth_origin,
                )
                for n in range(1, audio_max_order + 1)
            ]
        )
        self.audio_max_order = int(audio_max_order)
        self.n_el, self.n_az = n_el, n_az
        self.audio_azimuth_origin = float(audio_azimuth_origin)
        if isinstance(array, str):
            array = ArrayGeometry.preset(array)
        self.has_array = array is not None
        if array is not None:
            if not isinstance(array, ArrayGeometry):
                raise TypeError(f"array: expected an ArrayGeometry, a preset name or None, got {type(array).__name__}")
            order = min(array.max_order, audio_max_order) if array_order is None else int(array_order)
            self.encoder = SphericalArrayEncoder(
                array, order=order, fs=audio_fs, band=tuple(audio_band), radial_filter=radial_filter, max_gain_db=max_gain_db
            )
            self.num_mics = int(array.num_mics)
        else:
            self.encoder = nn.Identity()
            self.num_mics = 0
        self.projection = projection
        self.yaw = float(yaw)
        self.azimuth_direction = azimuth_direction
        self.mercator_lat_top = mercator_lat_top
        self._warp_kwargs = dict(
            projection=projection, yaw=float(yaw), azimuth_direction=azimuth_direction, in_height=n_el,
            in_width=n_az, azimuth_origin=float(audio_azimuth_origin), mercator_lat_top=mercator_lat_top,
        )
        if frame_size is not None:
            self.warp = SphereToImage(int(frame_size[0]), int(frame_size[1]), **self._warp_kwargs)
            self.warp_size = (int(frame_size[0]), int(frame_size[1]))
        else:
            self.warp = SphereToImage(n_el, n_az, **self._warp_kwargs)
            self.warp_size = (-1, -1)
        self._warps: Dict[Tuple[int, int], SphereToImage] = {}
        self.register_buffer("_dtype_probe", torch.zeros(0), persistent=False)

    repr_keys = ("name", "channels", "output", "pyramid.levels", "merge.collapse_level", "motion.estimator", "frame_size", "dtype")

    # ------------------------------------------------------------------ audio
    def _sphere_map(self, audio: Optional[Tensor], mics: Optional[Tensor], audio_map: Optional[Tensor], b: int) -> Optional[Tensor]:
        dtype = compute_dtype(self._dtype_probe.dtype)
        given = int(audio is not None) + int(mics is not None) + int(audio_map is not None)
        if given > 1:
            raise ValueError("audio, mics, audio_map: expected at most one audio input, got " + str(given))
        if audio_map is not None:
            if audio_map.dim() != 4 or audio_map.shape[1] != 1 or audio_map.shape[2] != self.n_el or audio_map.shape[3] != self.n_az:
                raise ValueError(
                    "audio_map: expected (B, 1, " + str(self.n_el) + ", " + str(self.n_az) + "), got shape " + str(list(audio_map.shape))
                )
            if audio_map.shape[0] != b:
                raise ValueError("audio_map: batch size " + str(audio_map.shape[0]) + " != frame batch size " + str(b))
            _check_real(audio_map, "audio_map")
            if checks_enabled():
                if not bool(torch.isfinite(audio_map).all()):
                    raise ValueError("audio_map: expected finite values, got NaN or inf")
                check_magnitude(audio_map, "audio_map", "(a loudness map)")
            return audio_map.to(dtype)
        if mics is not None:
            if not self.has_array:
                raise ValueError("mics: this model has no microphone array; build it with array=<preset or ArrayGeometry>")
            if mics.dim() != 3 or mics.shape[1] != self.num_mics:
                raise ValueError(
                    "mics: expected (B, " + str(self.num_mics) + ", T) microphone frames, got shape " + str(list(mics.shape))
                )
            _check_real(mics, "mics")
            if checks_enabled() and not bool(torch.isfinite(mics).all()):
                raise ValueError("mics: expected finite values, got NaN or inf")
            audio = self.encoder(mics.to(dtype))
        if audio is None:
            return None
        if audio.dim() != 3:
            raise ValueError("audio: expected SH frames (B, (N+1)^2, T), got shape " + str(list(audio.shape)))
        if audio.shape[0] != b:
            raise ValueError("audio: batch size " + str(audio.shape[0]) + " != frame batch size " + str(b))
        _check_real(audio, "audio")
        if checks_enabled() and not bool(torch.isfinite(audio).all()):
            raise ValueError("audio: expected finite values, got NaN or inf")
        c = audio.shape[1]
        order = int(round(float(c) ** 0.5)) - 1
        if (order + 1) * (order + 1) != c or order < 1 or order > self.audio_max_order:
            raise ValueError(
                "audio: expected (N+1)^2 channels with 1 <= N <= " + str(self.audio_max_order) + ", got " + str(c)
            )
        out = audio.new_zeros(0)
        for i, bf in enumerate(self.beamformers):
            if i + 1 == order:
                out = bf(audio.to(dtype))
        return out

    def _register(self, sphere: Tensor, h: int, w: int) -> Tensor:
        if self.warp_size[0] == h and self.warp_size[1] == w:
            return self.warp(sphere)
        if torch.jit.is_scripting():
            raise ValueError("frame: a scripted AVSMNet registers audio only at its frame_size; rebuild with frame_size=(H, W)")
        return self._eager_warp(h, w)(sphere)

    @torch.jit.unused
    def _eager_warp(self, h: int, w: int) -> SphereToImage:
        key = (h, w)
        if key not in self._warps:
            self._warps[key] = SphereToImage(h, w, **self._warp_kwargs).to(self._dtype_probe.device)
        return self._warps[key]

    # ----------------------------------------------------------------- motion
    def _motion_map(
        self, frame: Tensor, next_frame: Optional[Tensor], flow: Optional[Tensor], motion_map: Optional[Tensor]
    ) -> Tensor:
        b, h, w = frame.shape[0], frame.shape[2], frame.shape[3]
        dtype = compute_dtype(self._dtype_probe.dtype)
        given = int(next_frame is not None) + int(flow is not None) + int(motion_map is not None)
        if given > 1:
            raise ValueError("next_frame, flow, motion_map: expected at most one motion input, got " + str(given))
        if motion_map is not None:
            if motion_map.dim() != 4 or motion_map.shape[0] != b or motion_map.shape[1] != 1 or motion_map.shape[2] != h or motion_map.shape[3] != w:
                raise ValueError(
                    "motion_map: expected (B, 1, H, W) = " + str([b, 1, h, w]) + ", got shape " + str(list(motion_map.shape))
                )
            _check_real(motion_map, "motion_map")
            if checks_enabled():
                if not bool(torch.isfinite(motion_map).all()):
                    raise ValueError("motion_map: expected finite values, got NaN or inf")
                check_magnitude(motion_map, "motion_map", "pixels")
            return motion_map.to(dtype)
        if flow is not None:
            if flow.dim() != 4 or flow.shape[0] != b or flow.shape[1] != 2 or flow.shape[2] != h or flow.shape[3] != w:
                raise ValueError(
                    "flow: expected (B, 2, H, W) = " + str([b, 2, h, w]) + ", got shape " + str(list(flow.shape))
                )
            _check_real(flow, "flow")
            if checks_enabled():
                if not bool(torch.isfinite(flow).all()):
                    raise ValueError("flow: expected finite values, got NaN or inf")
                check_magnitude(flow, "flow", "pixels")
            f = flow.to(dtype)
            return torch.sqrt(f[:, 0:1] * f[:, 0:1] + f[:, 1:2] * f[:, 1:2])
        if next_frame is not None:
            if next_frame.shape != frame.shape:
                raise ValueError(
                    "next_frame: expected the frame's shape " + str(list(frame.shape)) + ", got " + str(list(next_frame.shape))
                )
            frame, next_frame = to_unit_range(frame, next_frame)  # the backends take [0, 1] floats or uint8
            return self.motion(frame, next_frame=next_frame).to(dtype)
        return torch.zeros(b, 1, h, w, dtype=dtype, device=frame.device)

    # ---------------------------------------------------------------- forward
    def forward(
        self,
        frame: Tensor,
        next_frame: Optional[Tensor] = None,
        flow: Optional[Tensor] = None,
        audio: Optional[Tensor] = None,
        audio_map: Optional[Tensor] = None,
        mics: Optional[Tensor] = None,
        motion_map: Optional[Tensor] = None,
    ) -> AVSMOutput:
        if not torch.jit.is_scripting():
            if isinstance(frame, (list, tuple)):
                extras = dict(next_frame=next_frame, flow=flow, audio=audio, audio_map=audio_map, mics=mics, motion_map=motion_map)
                return run_image_list(self.forward, frame, extras, "frame")  # type: ignore[return-value]
        check_frame(frame, "frame")
        if next_frame is not None:
            check_frame(next_frame, "next_frame")
        b, h, w = frame.shape[0], frame.shape[2], frame.shape[3]
        if h < 3 or w < 3:
            raise ValueError("frame: expected height and width >= 3 for the pyramid, got " + str(h) + "x" + str(w))
        out_dtype = self._dtype_probe.dtype
        dtype = compute_dtype(out_dtype)
        if checks_enabled():
            check_span(frame, "frame", dtype)
            if next_frame is not None:
                check_span(next_frame, "next_frame", dtype)
        with torch.autograd.profiler.record_function("avsm.features"):
            inten, color = self.features(frame, dtype)
        zeros = torch.zeros(b, 1, h, w, dtype=dtype, device=frame.device)
        with torch.autograd.profiler.record_function("avsm.motion"):
            motion = self._motion_map(frame, next_frame, flow, motion_map) if self.use_motion else zeros
        audio_img = zeros
        if self.use_audio:
            with torch.autograd.profiler.record_function("avsm.audio"):
                sphere = self._sphere_map(audio, mics, audio_map, b)
                if sphere is not None:
                    audio_img = self._register(sphere, h, w)
        maps = torch.cat([inten, color, motion, audio_img], dim=1)
        po = self.core(maps)
        with torch.autograd.profiler.record_function("avsm.fusion"):
            fused = self.fusion(po.conspicuity)
        if checks_enabled():
            check_finite_maps("AVSMNet", po.conspicuity, self.channels, {
                "vsm": fused.vsm, "asm": fused.asm, "avsm1": fused.avsm1, "avsm2": fused.avsm2, "avsm3": fused.avsm3})
        conspicuity = po.conspicuity.to(out_dtype)
        cons: Dict[str, Tensor] = {}
        for i, name in enumerate(self.channels):
            cons[name] = conspicuity[:, i : i + 1]
        if self.output == "vsm":
            sal = fused.vsm
        elif self.output == "asm":
            sal = fused.asm
        elif self.output == "avsm2":
            sal = fused.avsm2
        elif self.output == "avsm3":
            sal = fused.avsm3
        else:
            sal = fused.avsm1
        return AVSMOutput(
            sal.to(out_dtype), cons, fused.vsm.to(out_dtype), fused.asm.to(out_dtype), fused.avsm1.to(out_dtype),
            fused.avsm2.to(out_dtype), fused.avsm3.to(out_dtype), [g.to(out_dtype) for g in po.grouping],
            motion.to(out_dtype), audio_img.to(out_dtype),
        )

    @torch.jit.unused
    def output_shape(self, height: int, width: int, batch: int = 1) -> Tuple[int, int, int, int]:
        """Shape of every output map (``saliency``, ``vsm`` … ``avsm3``, each conspicuity map) for
        (batch, 3, height, width) frames; ``motion`` and ``audio`` are (batch, 1, height, width).

        Shape inference without data: no tensor is allocated.

        Examples:
            >>> AVSMNet().output_shape(256, 512)
            (1, 1, 25, 47)
        """
        return core_output_shape(self.core, height, width, batch)

    @torch.jit.unused
    def upsample(
        self, m: Tensor, size: Tuple[int, int], clip: bool = True, registration: str = "pyramid", rescale: Union[str, bool] = "auto"
    ) -> Tensor:
        """Upsample any output map to the frame size; see :func:`upsample_to_frame`."""
        return upsample_to_frame(m, size, clip, registration, self.core.pyramid.factor, rescale)
