"""MATLAB-exact image resampling (``imresize`` semantics) as cached separable matrix products.

The reference model resizes every pyramid level with MATLAB's ``imresize``: Keys cubic kernel
(a = -0.5) widened by 1/s when shrinking (antialiasing), nearest-neighbour for the border-ownership
cross-scale sums, weights normalised to sum 1, and a mirror boundary (ALGORITHM.md §2.2, App. A).
``torch.nn.functional.interpolate`` matches none of this, so each axis is a small float64 matrix
(or, for the nearest kernel, an index vector) built once per (size, scale) and applied by matmul:
whole on short axes, and on long ones block by block, each block of output samples times only the
input columns its taps reach, so that the cost stays linear in the frame size up to 4K panoramas.

Everything here is TorchScript-scriptable: the axis operators are computed with torch float64
arithmetic on the host and cached per size, dtype and device by :class:`MatlabResize`.
"""
from __future__ import annotations

import math
from typing import Dict, List, Tuple

import torch
from torch import Tensor, nn

__all__ = [
    "KERNELS",
    "BOUNDARIES",
    "VARIANTS",
    "scaled_size",
    "axis_matrix",
    "axis_nearest_index",
    "axis_blocks",
    "MatlabResize",
    "imresize",
    "resize_to",
    "resize_scaled",
]

KERNELS = ("cubic", "nearest")
BOUNDARIES = ("mirror", "clamp")
VARIANTS = ("matlab", "octave_native")
#: Axis length from which :class:`MatlabResize` applies the axis matrix block by block.
BANDED_MIN = 256
#: Output samples per block of that product.
BAND_BLOCK = 128


def scaled_size(n: int, scale: float) -> int:
    """Output length of the scale form: ``ceil(scale * n)`` in float64 (ALGORITHM.md §2.1)."""
    return int(math.ceil(float(scale) * float(n)))


def _check_choice(value: str, choices: Tuple[str, ...], name: str) -> None:
    if value not in choices:
        raise ValueError(f"{name}: expected one of {choices}, got {value!r}")


def _cubic(x: Tensor) -> Tensor:
    ax = x.abs()
    ax2 = ax * ax
    ax3 = ax2 * ax
    inner = (1.5 * ax3 - 2.5 * ax2 + 1.0) * (ax <= 1.0).to(x.dtype)
    outer = (-0.5 * ax3 + 2.5 * ax2 - 4.0 * ax + 2.0) * ((ax > 1.0) & (ax <= 2.0)).to(x.dtype)
    return inner + outer


def _fold(p: Tensor, n: int, boundary: str) -> Tensor:
    """Fold 1-based tap indices into 1..n (mirror with the edge repeated, or clamp)."""
    if boundary == "clamp":
        return p.clamp(1, n)
    m = torch.remainder(p - 1, 2 * n)
    return torch.where(m < n, m + 1, 2 * n - m)


def _taps(n_out: int, scale: float, width: float) -> Tuple[Tensor, Tensor]:
    """Continuous source positions u_q (n_out,) and integer tap indices (n_out, taps), 1-based."""
    q = torch.arange(1, n_out + 1, dtype=torch.float64)
    u = q / scale + 0.5 * (1.0 - 1.0 / scale)
    left = torch.floor(u - width / 2.0)
    ntaps = int(math.ceil(width)) + 2
    p = left.unsqueeze(1) + torch.arange(ntaps, dtype=torch.float64).unsqueeze(0)
    return u, p


def axis_matrix(
    n_in: int,
    n_out: int,
    scale: float,
    kernel: str = "cubic",
    antialias: bool = True,
    boundary: str = "mirror",
    variant: str = "matlab",
) -> Tensor:
    """Resampling matrix A (n_out, n_in), float64, such that ``y = A @ x`` resizes one axis.

    Args:
        n_in: input length.
        n_out: output length.
        scale: the axis scale that maps coordinates (the given factor in the scale form,
            ``n_out / n_in`` in the size form).
        kernel: ``"cubic"`` (Keys, a = -0.5) or ``"nearest"``.
        antialias: widen the cubic kernel by 1/scale when shrinking (never for nearest).
        boundary: ``"mirror"`` (current MATLAB) or ``"clamp"`` (older MATLAB).
        variant: ``"matlab"`` (normalised weights) or ``"octave_native"`` (unnormalised
            widened taps, GNU Octave image 2.14; comparisons only).
    """
    _check_choice(kernel, KERNELS, "kernel")
    _check_choice(boundary, BOUNDARIES, "boundary")
    _check_choice(variant, VARIANTS, "variant")
    if n_in < 1 or n_out < 1:
        raise ValueError(f"n_in, n_out: expected lengths >= 1, got {n_in} and {n_out}")
    if not scale > 0.0:
        raise ValueError(f"scale: expected a positive factor, got {scale}")
    return _axis_matrix(n_in, n_out, scale, kernel, antialias, boundary, variant)


def _axis_matrix(
    n_in: int, n_out: int, scale: float, kernel: str, antialias: bool, boundary: str, variant: str
) -> Tensor:
    if variant == "octave_native" and scale == 1.0 and n_in == n_out:
        return torch.eye(n_in, dtype=torch.float64)
    widen = kernel == "cubic" and antialias and scale < 1.0
    base_width = 4.0 if kernel == "cubic" else 1.0
    width = base_width / scale if widen else base_width
    u, p = _taps(n_out, scale, width)
    d = u.unsqueeze(1) - p
    if kernel == "cubic":
        w = scale * _cubic(scale * d) if widen else _cubic(d)
    else:
        w = ((d >= -0.5) & (d < 0.5)).to(torch.float64)
    if variant == "matlab" or kernel == "nearest" or not widen:
        w = w / w.sum(dim=1, keepdim=True)
    idx = _fold(p.to(torch.int64), n_in, boundary) - 1
    a = torch.zeros(n_out, n_in, dtype=torch.float64)
    a.scatter_add_(1, idx, w)
    return a


def axis_blocks(a: Tensor, block: int) -> List[List[int]]:
    """Input window of every block of ``block`` consecutive rows of a resampling matrix ``a``
    (n_out, n_in): per block [first, last + 1], the columns of the block's nonzero taps.

    The taps of a row lie next to its source position, so a block's window is about
    ``block / scale`` plus the kernel width wide, however long the axis is.
    """
    n_out = a.shape[0]
    cols = torch.arange(a.shape[1], dtype=torch.int64)
    nz = a != 0
    first = torch.where(nz, cols, a.shape[1]).amin(dim=1)
    last = torch.where(nz, cols, -1).amax(dim=1)
    out: List[List[int]] = []
    for r0 in range(0, n_out, block):
        r1 = min(n_out, r0 + block)
        out.append([int(first[r0:r1].min()), int(last[r0:r1].max()) + 1])
    return out


def axis_nearest_index(n_in: int, n_out: int, scale: float, boundary: str = "mirror") -> Tensor:
    """Source index (n_out,) int64 of the nearest-neighbour resize of one axis (0-based)."""
    a = _axis_matrix(n_in, n_out, scale, "nearest", False, boundary, "matlab")
    return a.argmax(dim=1)


class MatlabResize(nn.Module):
    """MATLAB ``imresize`` on the last two dimensions, with per-size cached axis operators.

    The operators are built in float64 on the host the first time a (size, scale, kernel) is
    seen and cached per dtype and device; sizes are taken from the input in ``forward``.

    Args:
        boundary: ``"mirror"`` or ``"clamp"`` (ALGORITHM.md App. A.2).
        variant: ``"matlab"`` or ``"octave_native"`` (App. A.3).
        antialias: antialias cubic shrinking (default True).

    Shape:
        - Input: (..., H, W)
        - Output: (..., H', W')

    Examples:
        >>> import torch
        >>> MatlabResize()(torch.rand(1, 1, 16, 16), 8, 12).shape
        torch.Size([1, 1, 8, 12])
    """

    __annotations__ = {"_cache": Dict[str, Tensor], "_windows": Dict[str, List[List[int]]]}

    def __init__(self, boundary: str = "mirror", variant: str = "matlab", antialias: bool = True) -> None:
        super().__init__()
        _check_choice(boundary, BOUNDARIES, "boundary")
        _check_choice(variant, VARIANTS, "variant")
        self.boundary = boundary
        self.variant = variant
        self.antialias = antialias
        #: axes at least this long are resampled block by block, shorter ones by one matrix product
        self.banded_min = BANDED_MIN
        self.band_block = BAND_BLOCK
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})
        self._windows = torch.jit.annotate(Dict[str, List[List[int]]], {})

    def _matrix(self, n_in: int, n_out: int, scale: float, kernel: str, x: Tensor) -> Tensor:
        key = "m" + kernel + str(n_in) + "_" + str(n_out) + "_" + str(scale) + str(x.dtype) + str(x.device)
        if key not in self._cache:
            a = _axis_matrix(n_in, n_out, scale, kernel, self.antialias, self.boundary, self.variant)
            self._cache[key] = a.to(dtype=x.dtype, device=x.device)
        return self._cache[key]

    def _resample_axis(self, x: Tensor, dim: int, n_out: int, scale: float, kernel: str) -> Tensor:
        """Resample dimension ``dim`` (-2 or -1) of ``x`` to ``n_out`` by the axis matrix: one
        product on short axes; on axes of at least ``banded_min`` samples, blocks of
        ``band_block`` output samples each times its input window (:func:`axis_blocks`), so the
        cost per output sample stays constant instead of growing with the axis length."""
        n_in = x.shape[dim]
        a = self._matrix(n_in, n_out, scale, kernel, x)
        if n_in < self.banded_min:
            if dim == -2:
                return torch.matmul(a, x)
            return torch.matmul(x, a.t())
        key = "b" + kernel + str(n_in) + "_" + str(n_out) + "_" + str(scale)
        if key not in self._windows:
            # from the float64 matrix: the windows then hold for every dtype sharing this key
            host = _axis_matrix(n_in, n_out, scale, kernel, self.antialias, self.boundary, self.variant)
            self._windows[key] = axis_blocks(host, self.band_block)
        win = self._windows[key]
        shape = list(x.shape)
        shape[dim] = n_out
        y = torch.empty(shape, dtype=x.dtype, device=x.device)
        for b in range(len(win)):
            r0 = b * self.band_block
            r1 = min(n_out, r0 + self.band_block)
            c0, c1 = win[b][0], win[b][1]
            if dim == -2:
                y[..., r0:r1, :] = torch.matmul(a[r0:r1, c0:c1], x[..., c0:c1, :])
            else:
                y[..., r0:r1] = torch.matmul(x[..., c0:c1], a[r0:r1, c0:c1].t())
        return y

    def _index(self, n_in: int, n_out: int, scale: float, x: Tensor) -> Tensor:
        key = "i" + str(n_in) + "_" + str(n_out) + "_" + str(scale) + str(x.device)
        if key not in self._cache:
            self._cache[key] = axis_nearest_index(n_in, n_out, scale, self.boundary).to(x.device)
        return self._cache[key]

    @torch.jit.export
    def resize(self, x: Tensor, out_h: int, out_w: int, scale_h: float, scale_w: float, kernel: str) -> Tensor:
        """Resize the last two dims of ``x`` to (out_h, out_w) with the given axis scales."""
        h = x.shape[-2]
        w = x.shape[-1]
        if kernel == "nearest":
            if out_h != h or scale_h != 1.0:
                x = x.index_select(-2, self._index(h, out_h, scale_h, x))
            if out_w != w or scale_w != 1.0:
                x = x.index_select(-1, self._index(w, out_w, scale_w, x))
            return x
        # MATLAB resizes the axis with the smaller scale first (rows first on ties).
        if scale_h <= scale_w:
            if out_h != h or scale_h != 1.0:
                x = self._resample_axis(x, -2, out_h, scale_h, kernel)
            if out_w != w or scale_w != 1.0:
                x = self._resample_axis(x, -1, out_w, scale_w, kernel)
        else:
            if out_w != w or scale_w != 1.0:
                x = self._resample_axis(x, -1, out_w, scale_w, kernel)
            if out_h != h or scale_h != 1.0:
                x = self._resample_axis(x, -2, out_h, scale_h, kernel)
        return x

    @torch.jit.export
    def by_scale(self, x: Tensor, scale: float, kernel: str = "cubic") -> Tensor:
        """Scale form Z(X; s): output ``ceil(s·H) × ceil(s·W)``, mapping scale ``s`` on both axes."""
        out_h = int(math.ceil(scale * float(x.shape[-2])))
        out_w = int(math.ceil(scale * float(x.shape[-1])))
        return self.resize(x, out_h, out_w, scale, scale, kernel)

    @torch.jit.export
    def to_size(self, x: Tensor, out_h: int, out_w: int, kernel: str = "cubic") -> Tensor:
        """Size form Z(X; (H', W')): axis scales ``H'/H`` and ``W'/W``."""
        scale_h = float(out_h) / float(x.shape[-2])
        scale_w = float(out_w) / float(x.shape[-1])
        return self.resize(x, out_h, out_w, scale_h, scale_w, kernel)

    def forward(self, x: Tensor, out_h: int, out_w: int, kernel: str = "cubic") -> Tensor:
        return self.to_size(x, out_h, out_w, kernel)


_DEFAULT = MatlabResize()


def imresize(x: Tensor, scale: float, kernel: str = "cubic") -> Tensor:
    """Functional scale form (module-level cache); see :class:`MatlabResize`."""
    _check_map(x, "x")
    return _DEFAULT.by_scale(x, scale, kernel)


def resize_to(x: Tensor, size: Tuple[int, int], kernel: str = "cubic") -> Tensor:
    """Functional size form: resize the last two dims of ``x`` to ``size = (H', W')``.

    Example:
        >>> resize_to(torch.rand(1, 1, 44, 58), (480, 640)).shape
        torch.Size([1, 1, 480, 640])
    """
    _check_map(x, "x")
    if len(size) != 2 or int(size[0]) < 1 or int(size[1]) < 1:
        raise ValueError(f"size: expected (H, W) with both >= 1, got {tuple(size)}")
    _check_choice(kernel, KERNELS, "kernel")
    return _DEFAULT.to_size(x, int(size[0]), int(size[1]), kernel)


def resize_scaled(x: Tensor, size: Tuple[int, int], scale: Tuple[float, float], kernel: str = "cubic") -> Tensor:
    """Resize to ``size = (H', W')`` with explicit mapping scales ``scale = (s_h, s_w)``.

    MATLAB's ``imresize`` with both a scale and an output size: output pixel x (1-based) samples
    the input at u = x / s + ½ (1 − 1/s), so the output grid keeps the input's geometry whatever
    the pixel count (the scale form is the case H' = ⌈s·H⌉, the size form s = H'/H).

    Example:
        >>> resize_scaled(torch.rand(1, 1, 25, 47), (256, 512), (11.31, 11.31)).shape
        torch.Size([1, 1, 256, 512])
    """
    _check_map(x, "x")
    if len(size) != 2 or int(size[0]) < 1 or int(size[1]) < 1:
        raise ValueError(f"size: expected (H, W) with both >= 1, got {tuple(size)}")
    if len(scale) != 2 or not all(math.isfinite(float(s)) and float(s) > 0.0 for s in scale):
        raise ValueError(f"scale: expected two positive finite scales, got {tuple(scale)}")
    _check_choice(kernel, KERNELS, "kernel")
    return _DEFAULT.resize(x, int(size[0]), int(size[1]), float(scale[0]), float(scale[1]), kernel)


def _check_map(x: Tensor, name: str) -> None:
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor, got {type(x).__name__}")
    if x.dim() < 2:
        raise ValueError(f"{name}: expected a tensor of shape (..., H, W), got shape {tuple(x.shape)}")
    if not x.is_floating_point():
        raise TypeError(f"{name}: expected a floating-point tensor, got {x.dtype}")
