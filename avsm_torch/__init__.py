"""avsm_torch: proto-object based audio-visual saliency as fixed-weight PyTorch modules.

Examples:
    >>> import torch, avsm_torch
    >>> m = avsm_torch.create_model("russell2014")
    >>> out = m(torch.rand(1, 3, 120, 160))
    >>> out.saliency.shape
    torch.Size([1, 1, 13, 16])
"""
from .proto.border_ownership import BorderOwnership
from .proto.centre_surround import CentreSurround
from .proto.edges import EdgeEnergy
from .proto.features import FeatureExtractor
from .proto.grouping import Grouping
from .proto.merge import AcrossScaleMerge
from .models.fusion import SeedFusion
from .models import (
    AVSMNet,
    AVSMOutput,
    AVSMStream,
    Russell2014,
    SaliencyOutput,
    create_model,
    get_config,
    is_model,
    list_models,
    model_entrypoint,
    register_model,
    upsample_to_frame,
)
from .ops.normalization import CSNorm, IttiNorm, Rescale
from .proto.core import ProtoObjectCore, SubChannelLayout
from .proto.pyramid import ImagePyramid
from .ops.resize import MatlabResize

__version__ = "0.1.0"

__all__ = [
    "AVSMNet",
    "AVSMOutput",
    "AVSMStream",
    "SeedFusion",
    "upsample_to_frame",
    "AcrossScaleMerge",
    "BorderOwnership",
    "CSNorm",
    "CentreSurround",
    "EdgeEnergy",
    "FeatureExtractor",
    "Grouping",
    "ImagePyramid",
    "IttiNorm",
    "MatlabResize",
    "ProtoObjectCore",
    "Rescale",
    "Russell2014",
    "SaliencyOutput",
    "SubChannelLayout",
    "create_model",
    "get_config",
    "is_model",
    "list_models",
    "model_entrypoint",
    "register_model",
]
