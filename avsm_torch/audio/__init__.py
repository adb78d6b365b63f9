"""Auditory channel: spherical harmonics, array encoding, SH beamforming and panorama maps.

Conventions and formulas: AUDIO.md (right-handed x front / y left / z up, azimuth φ counter-
clockwise from the front, colatitude θ from the zenith; ambiX = ACN order, SN3D, no CS phase).

Typical use::

    geom = ArrayGeometry.preset("visisonics64")            # or ArrayGeometry.from_json(calibration)
    enc = SphericalArrayEncoder(geom, order=7, fs=44100)   # (B, M, T) -> (B, 64, T) ambiX
    bf = AudioBeamformer(order=7, fs=44100)                # (B, 64, T) -> (B, 1, 64, 128) power
    pano = SphereToImage(256, 512, "equirectangular")(bf(enc(mics)))
    # same map without the inverse/forward DFT pair between encoder and beamformer:
    power = bf.power_from_covariance(bf.covariance_from_spectrum(*enc.band_spectrum(mics), mics.shape[-1]))
    az, col = peak_direction(power, bf.azimuths, bf.colatitudes)   # sub-grid refined, radians
    u, v = direction_to_pixel(az, col, 256, 512)                   # where it is on the panorama
"""
from .ambix import frame_bounds, frames, num_frames, read_ambix, read_multichannel, stack_frames
from .arrays import PRESETS, ArrayGeometry
from .beamformer import BEAMS, AudioBeamformer, beam_pattern, modal_weights
from .encoder import SphericalArrayEncoder, band_bins
from .peaks import angular_distance, find_peaks, peak_direction
from .projection import SphereToImage, direction_to_pixel, mercator_lat_range, pixel_to_direction
from .radial import mode_strength, radial_filter
from .sh import (
    ambix_to_fuma,
    convert_normalization,
    fuma_to_ambix,
    legendre,
    normalization_factors,
    real_sh,
    sh_azimuth_factors,
    sh_colatitude_factors,
)

__all__ = [
    "ArrayGeometry",
    "PRESETS",
    "SphericalArrayEncoder",
    "AudioBeamformer",
    "SphereToImage",
    "BEAMS",
    "modal_weights",
    "beam_pattern",
    "band_bins",
    "peak_direction",
    "find_peaks",
    "angular_distance",
    "direction_to_pixel",
    "pixel_to_direction",
    "mercator_lat_range",
    "mode_strength",
    "radial_filter",
    "real_sh",
    "sh_azimuth_factors",
    "sh_colatitude_factors",
    "legendre",
    "normalization_factors",
    "convert_normalization",
    "fuma_to_ambix",
    "ambix_to_fuma",
    "read_ambix",
    "read_multichannel",
    "frame_bounds",
    "frames",
    "num_frames",
    "stack_frames",
]
