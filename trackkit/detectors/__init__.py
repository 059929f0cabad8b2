"""Pluggable detectors: a :class:`Detector` protocol, a registry, ONNX/torch runtimes and decoders.

``make_detector("centernet", "model.onnx")(frame) -> Detections``. Kinds: ``centernet``
(DLA-34/FairMOT/LMOT heads), ``petr`` (PETRv2 query decoder, 3D), ``matnet`` (MATNet matching
head, SOT candidates), ``hog`` (OpenCV's people detector, no weights needed). onnxruntime and
torch are optional and imported only when a model needs them.
"""
from .base import BaseDetector, Detector, DetectorOutput, InputSpec, Letterbox, preprocess
from .centernet import CenterNetConfig, CenterNetDetector, decode_centernet
from .matnet import MatnetConfig, MatnetDetector, decode_matnet
from .petr import PetrConfig, PetrDetector, decode_petr, encode_petr_boxes
from .registry import available_detectors, make_detector, register_detector
from .runtime import OnnxRuntime, TorchRuntime, load_runtime

__all__ = [
    "BaseDetector",
    "CenterNetConfig",
    "CenterNetDetector",
    "Detector",
    "DetectorOutput",
    "InputSpec",
    "Letterbox",
    "MatnetConfig",
    "MatnetDetector",
    "OnnxRuntime",
    "PetrConfig",
    "PetrDetector",
    "TorchRuntime",
    "available_detectors",
    "decode_centernet",
    "decode_matnet",
    "decode_petr",
    "encode_petr_boxes",
    "load_runtime",
    "make_detector",
    "preprocess",
    "register_detector",
]
