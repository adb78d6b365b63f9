"""avsm_torch: proto-object based audio-visual saliency as fixed-weight PyTorch modules."""

__version__ = "0.1.0"
