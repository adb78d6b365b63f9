"""Saliency metrics with the MIT saliency benchmark's definitions, planar and 360°.

Every metric takes the saliency map first, (H, W) or (B, H, W), and returns a tensor of shape ()
or (B,). Location-based metrics take a binary fixation map (non-zero = fixated pixel):
:func:`auc_judd`, :func:`auc_borji`, :func:`auc_shuffled` (plus other images' fixations),
:func:`nss`, :func:`information_gain` (plus a baseline map). Distribution-based metrics take a
continuous fixation density: :func:`cc`, :func:`kld`, :func:`sim`, :func:`emd` (needs POT).
``sphere=True`` gives the 360° (equirectangular, solid-angle weighted) forms. The definitions
follow Bylinskii et al., "What do different evaluation metrics tell us about saliency models?"
(TPAMI 2018) and the benchmark's MATLAB code; each docstring states its normalisation, epsilon,
tie rule and resizing.

Example:
    >>> import torch
    >>> from avsm_torch import metrics
    >>> s = torch.rand(2, 48, 64); f = torch.zeros(2, 96, 128); f[:, 40, 60] = 1
    >>> metrics.auc_judd(s, f).shape
    torch.Size([2])
"""
from .auc_borji import auc_borji
from .auc_judd import auc_judd
from .auc_shuffled import auc_shuffled
from .cc import cc
from .emd import emd
from .fixations import fixation_density, fixation_map, points_to_pixels
from .information_gain import information_gain
from .kld import kld
from .nss import nss
from .registry import METRICS, LOCATION_METRICS, DISTRIBUTION_METRICS, resolve_metrics
from .sim import sim
from .sphere import great_circle, lonlat_to_pixel, pixel_to_lonlat, sphere_weights

__all__ = [
    "auc_judd",
    "auc_borji",
    "auc_shuffled",
    "nss",
    "cc",
    "kld",
    "sim",
    "information_gain",
    "emd",
    "fixation_map",
    "fixation_density",
    "points_to_pixels",
    "sphere_weights",
    "lonlat_to_pixel",
    "pixel_to_lonlat",
    "great_circle",
    "METRICS",
    "LOCATION_METRICS",
    "DISTRIBUTION_METRICS",
    "resolve_metrics",
]
