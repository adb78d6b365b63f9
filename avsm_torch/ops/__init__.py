"""Stateless numerics shared by the stages: MATLAB-exact resampling, kernel builders, FFT
correlation and the normalizations N / N1 / R.

- :mod:`.resize`: ``imresize`` as cached per-size axis matrices (:class:`MatlabResize`).
- :mod:`.kernels`: DoG, Gabor and von Mises kernel builders (pure functions on numpy arrays).
- :mod:`.spectral`: FFT correlation with cached kernel spectra.
- :mod:`.normalization`: Itti's N, the CS-pyramid normalisation, linear rescale R.
"""
from .normalization import CSNorm, IttiNorm, Rescale, cs_gain, cs_normalize, itti_normalize, lin_rescale
from .resize import MatlabResize, resize_scaled, resize_to
from .spectral import SpectralCorrelator, fft_size, smooth_size

__all__ = [
    "CSNorm",
    "IttiNorm",
    "Rescale",
    "cs_gain",
    "cs_normalize",
    "itti_normalize",
    "lin_rescale",
    "MatlabResize",
    "resize_scaled",
    "resize_to",
    "SpectralCorrelator",
    "smooth_size",
    "fft_size",
]
