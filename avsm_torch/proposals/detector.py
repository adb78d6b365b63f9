"""A drop-in proposal stage for torchvision's two-stage detectors: ``detector.rpn = AVSMProposalStage(model)``.

The stage has the call signature and the return of torchvision's ``RegionProposalNetwork``:
``(images: ImageList, features, targets=None) -> (boxes per image, losses)``. It ignores the
backbone features and runs a proto-object saliency model on the images themselves, then
:class:`~avsm_torch.proposals.ProtoObjectProposer` turns the model's grouping pyramid and saliency
map into boxes. It has no trainable parameters and returns no losses, so a detector trained with it
learns only its ROI heads (and backbone); torchvision's ``RoIHeads`` adds the ground-truth boxes to
the proposals itself in training mode.

Conventions kept:

- the saliency model sees every image cropped to its ``images.image_sizes`` entry, never the
  zero padding of the batched tensor; images of equal size are run as one batch;
- ``GeneralizedRCNNTransform`` has normalised the images with the ImageNet mean / std, per channel.
  The model's frame normalisation is one global min-max over all three planes (ALGORITHM.md §1.1):
  invariant to one affine change of all planes, but not to three different ones, which would
  shift the colour opponency. So the stage undoes the normalisation (``x·std + mean``) first; pass
  the transform's ``image_mean`` / ``image_std`` when they differ from torchvision's defaults, or
  use :meth:`AVSMProposalStage.attach`, which reads them from the detector;
- boxes are xyxy in the transformed image's pixels (the coordinate frame of ``image_sizes``),
  clipped to each image's size; the detector's ``postprocess`` maps detections back to the
  original image.
"""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence, Tuple

import torch
from torch import Tensor, nn
from torchvision.models.detection.image_list import ImageList

from .proposer import ProtoObjectProposer

__all__ = ["AVSMProposalStage"]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class AVSMProposalStage(nn.Module):
    """Region proposals from a proto-object saliency model, in place of a detector's RPN.

    Args:
        model: a zoo model (``avsm_torch.create_model(...)``) whose output has ``.saliency`` and
            ``.grouping``.
        max_proposals: proposals per image (the role of the RPN's ``post_nms_top_n``; 300).
        image_mean, image_std: the detector transform's normalisation, undone before the model
            runs (ImageNet defaults); ``None`` feeds the normalised images unchanged.
        proposer: a configured :class:`ProtoObjectProposer` (its ``max_proposals`` is replaced by
            this stage's); default: one with the proposer's defaults.
        min_range: a frame whose un-normalised values span less than this is blank (1e-4; 8-bit
            images step by 3.9e-3): it gets no proposals instead of amplified round-off.

    Shape:
        - images.tensors: (B, 3, H_pad, W_pad) float, ``images.image_sizes``: B pairs (h_i, w_i).
        - Output: (list of B tensors (K_i, 4) xyxy in transformed-image pixels, ``{}``).

    Example:
        >>> import torchvision, avsm_torch
        >>> det = torchvision.models.detection.fasterrcnn_mobilenet_v3_large_fpn(
        ...     weights=None, weights_backbone=None, num_classes=3, min_size=128, max_size=160)
        >>> det.rpn = AVSMProposalStage(avsm_torch.create_model("russell2014"))
    """

    def __init__(
        self,
        model: nn.Module,
        max_proposals: int = 300,
        image_mean: Optional[Sequence[float]] = IMAGENET_MEAN,
        image_std: Optional[Sequence[float]] = IMAGENET_STD,
        proposer: Optional[ProtoObjectProposer] = None,
        min_range: float = 1e-4,
    ) -> None:
        super().__init__()
        if not isinstance(model, nn.Module):
            raise TypeError(f"model: expected an nn.Module (a zoo model), got {type(model).__name__}")
        if int(max_proposals) < 1:
            raise ValueError(f"max_proposals: expected an integer >= 1, got {max_proposals}")
        if (image_mean is None) != (image_std is None):
            raise ValueError("image_mean, image_std: expected both or neither, got one of them")
        if proposer is None:
            if hasattr(model, "core"):  # the model's own R0, factor and collapse level
                proposer = ProtoObjectProposer.for_model(model, max_proposals=int(max_proposals))
            else:
                proposer = ProtoObjectProposer(max_proposals=int(max_proposals))
        elif not isinstance(proposer, ProtoObjectProposer):
            raise TypeError(f"proposer: expected a ProtoObjectProposer, got {type(proposer).__name__}")
        proposer.max_proposals = int(max_proposals)
        self.model = model
        self.proposer = proposer
        self.max_proposals = int(max_proposals)
        self.min_range = float(min_range)
        self.unnormalize = image_mean is not None
        mean = [float(v) for v in image_mean] if image_mean is not None else [0.0, 0.0, 0.0]
        std = [float(v) for v in image_std] if image_std is not None else [1.0, 1.0, 1.0]
        if len(mean) != 3 or len(std) != 3:
            raise ValueError(f"image_mean, image_std: expected 3 values each, got {len(mean)} and {len(std)}")
        if min(std) <= 0:
            raise ValueError(f"image_std: expected positive values, got {std}")
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float64).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std, dtype=torch.float64).view(1, 3, 1, 1), persistent=False)

    @classmethod
    def attach(cls, detector: nn.Module, model: nn.Module, max_proposals: int = 300, proposer: Optional[ProtoObjectProposer] = None) -> "AVSMProposalStage":
        """Build a stage with the detector transform's mean / std and set it as ``detector.rpn``."""
        tr = getattr(detector, "transform", None)
        if tr is None or not hasattr(detector, "rpn"):
            raise TypeError(f"detector: expected a torchvision GeneralizedRCNN (with .transform and .rpn), got {type(detector).__name__}")
        stage = cls(model, max_proposals, tuple(tr.image_mean), tuple(tr.image_std), proposer)
        detector.rpn = stage
        return stage

    def _run(self, x: Tensor, h: int, w: int) -> List[Dict[str, Tensor]]:
        if self.unnormalize:
            x = x * self.std.to(x.dtype) + self.mean.to(x.dtype)
        # A blank frame comes back from (x - mean) / std · std + mean with float round-off
        # (~1e-7) that the model's global min-max would stretch to full contrast: frames whose
        # range is below min_range carry no structure and are zeroed.
        rng = x.amax(dim=(1, 2, 3), keepdim=True) - x.amin(dim=(1, 2, 3), keepdim=True)
        x = torch.where(rng < self.min_range, torch.zeros_like(x), x)
        out = self.model(x)
        return self.proposer.propose(out.saliency, out.grouping, [h, w])

    def forward(
        self,
        images: ImageList,
        features: Dict[str, Tensor],
        targets: Optional[List[Dict[str, Tensor]]] = None,
    ) -> Tuple[List[Tensor], Dict[str, Tensor]]:
        """Proposals per image (transformed-image pixels) and an empty loss dict."""
        x = images.tensors
        sizes = images.image_sizes
        if x.dim() != 4 or x.shape[1] != 3:
            raise ValueError(f"images.tensors: expected shape (B, 3, H, W), got {list(x.shape)}")
        n = x.shape[0]
        if len(sizes) != n:
            raise ValueError(f"images.image_sizes: expected {n} sizes, got {len(sizes)}")
        for i in range(n):
            if sizes[i][0] > x.shape[2] or sizes[i][1] > x.shape[3] or sizes[i][0] < 1 or sizes[i][1] < 1:
                raise ValueError(
                    f"images.image_sizes: entry {i} is {sizes[i]}, expected within the padded tensor's "
                    f"{x.shape[2]}x{x.shape[3]}"
                )
        boxes: List[Tensor] = [torch.zeros(0, 4, dtype=x.dtype, device=x.device) for _ in range(n)]
        done: List[bool] = [False for _ in range(n)]
        with torch.no_grad():
            for i in range(n):
                if done[i]:
                    continue
                h, w = sizes[i][0], sizes[i][1]
                group: List[int] = []
                for j in range(i, n):
                    if not done[j] and sizes[j][0] == h and sizes[j][1] == w:
                        group.append(j)
                        done[j] = True
                idx = torch.tensor(group, dtype=torch.long, device=x.device)
                props = self._run(x.index_select(0, idx)[:, :, :h, :w], h, w)
                for k in range(len(group)):
                    boxes[group[k]] = props[k]["boxes"].to(x.dtype)
        losses: Dict[str, Tensor] = {}
        return boxes, losses
