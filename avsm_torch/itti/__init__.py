"""The Itti–Koch–Niebur 1998 baseline as D. Walther's SaliencyToolbox computes it by default (ITTI.md).

Examples:
    >>> import torch
    >>> from avsm_torch.itti import Itti1998
    >>> out = Itti1998()(torch.rand(2, 3, 480, 640))
    >>> out.saliency.shape, out.conspicuity["color"].shape
    (torch.Size([2, 1, 30, 40]), torch.Size([2, 1, 30, 40]))
"""
from .across_scale import AcrossScaleDifference, attenuation_width, cs_pairs
from .features import IttiFeatures
from .gabor import GaborOrientation, gabor_kernel
from .model import FEATURES, NORMTYPES, Itti1998, IttiOutput, build_itti1998
from .normalization import IterativeNormalization, LocalMaxNormalization, range_rescale
from .pyramid import DyadicPyramid, dyadic_sizes

__all__ = [
    "Itti1998",
    "IttiOutput",
    "build_itti1998",
    "FEATURES",
    "NORMTYPES",
    "IttiFeatures",
    "DyadicPyramid",
    "dyadic_sizes",
    "GaborOrientation",
    "gabor_kernel",
    "AcrossScaleDifference",
    "cs_pairs",
    "attenuation_width",
    "IterativeNormalization",
    "LocalMaxNormalization",
    "range_rescale",
]
