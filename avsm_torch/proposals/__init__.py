"""Region proposals from proto-objects, and their adapter for torchvision's two-stage detectors.

- :class:`ProtoObjectProposer` (:mod:`.proposer`): boxes, scores and proto-object scales from a
  model's grouping pyramid (components of its finest levels, ranked by contrast, tightness and a vote).
- :class:`AVSMProposalStage` (:mod:`.detector`): ``detector.rpn = AVSMProposalStage(model)``.
"""
from .detector import AVSMProposalStage
from .proposer import ProtoObjectProposer, basins, component_boxes, connected_components, split_wrapped_boxes

__all__ = ["ProtoObjectProposer", "AVSMProposalStage", "split_wrapped_boxes", "connected_components", "component_boxes", "basins"]
