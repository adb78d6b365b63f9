"""Zoo models and the registry."""
from .registry import create_model, get_config, is_model, list_models, model_entrypoint, register_model
from .avsm import AVSMNet, AVSMOutput, upsample_to_frame
from .russell import Russell2014, SaliencyOutput
from .stream import AVSMStream
from . import zoo  # noqa: F401  (registers the builders)

__all__ = ["AVSMNet", "AVSMOutput", "AVSMStream", "upsample_to_frame", "create_model", "get_config", "is_model", "list_models", "model_entrypoint", "register_model", "Russell2014", "SaliencyOutput"]
