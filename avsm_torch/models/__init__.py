"""Zoo models and the registry."""
from .registry import create_model, get_config, list_models, register_model
from .russell import Russell2014, SaliencyOutput
from . import zoo  # noqa: F401  (registers the builders)

__all__ = ["create_model", "get_config", "list_models", "register_model", "Russell2014", "SaliencyOutput"]
