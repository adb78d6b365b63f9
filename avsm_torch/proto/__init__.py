"""The proto-object machinery of Russell et al. (2014), in data-flow order (ALGORITHM.md §1-§8).

frame → :mod:`.features` (intensity, colour opponency) → :mod:`.pyramid` (half-octave levels) →
:mod:`.centre_surround` (DoG / even Gabor) and :mod:`.edges` (complex cells), run together by
:mod:`.level_bank` → CS normalisation → :mod:`.border_ownership` → :mod:`.grouping` → N →
:mod:`.merge` (across scales) → conspicuity maps. :mod:`.core` (:class:`ProtoObjectCore`) runs
the whole chain for every channel at once.
"""
from .border_ownership import BorderOwnership
from .centre_surround import CentreSurround
from .core import MAP_SLOTS, ProtoObjectCore, ProtoObjectMaps, SubChannelLayout, layout_for
from .edges import EdgeEnergy
from .features import FeatureExtractor
from .grouping import Grouping
from .level_bank import LevelFilterBank
from .merge import AcrossScaleMerge
from .pyramid import ImagePyramid

__all__ = [
    "FeatureExtractor",
    "ImagePyramid",
    "CentreSurround",
    "EdgeEnergy",
    "LevelFilterBank",
    "BorderOwnership",
    "Grouping",
    "AcrossScaleMerge",
    "ProtoObjectCore",
    "ProtoObjectMaps",
    "SubChannelLayout",
    "MAP_SLOTS",
    "layout_for",
]
