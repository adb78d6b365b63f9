"""Zoo models and the registry."""
from .registry import create_model, get_config, list_models, register_model
from .russell import Russell2014, SaliencyOutput
from . import zoo  # noqa: F401  (registers the builders)


def __getattr__(name):  # AVSMNet pulls in the audio and motion channels: import on first use
    if name in ("AVSMNet", "AVSMOutput", "upsample_to_frame"):
        from . import avsm

        return getattr(avsm, name)
    if name == "AVSMStream":
        from .stream import AVSMStream

        return AVSMStream
    raise AttributeError(name)

__all__ = ["AVSMNet", "AVSMOutput", "AVSMStream", "upsample_to_frame", "create_model", "get_config", "list_models", "register_model", "Russell2014", "SaliencyOutput"]
