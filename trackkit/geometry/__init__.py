"""Box geometry: 2D conversions and IoU family (:mod:`.boxes2d`), 3D boxes (:mod:`.boxes3d`)."""
from .boxes2d import (
    cxcywh_to_xyxy,
    diou_matrix,
    giou_matrix,
    iou_matrix,
    xyah_to_xyxy,
    xysr_to_xyxy,
    xywh_to_xyxy,
    xyxy_to_cxcywh,
    xyxy_to_xyah,
    xyxy_to_xysr,
    xyxy_to_xywh,
)

__all__ = [
    "cxcywh_to_xyxy", "diou_matrix", "giou_matrix", "iou_matrix", "xyah_to_xyxy", "xysr_to_xyxy",
    "xywh_to_xyxy", "xyxy_to_cxcywh", "xyxy_to_xyah", "xyxy_to_xysr", "xyxy_to_xywh",
]
