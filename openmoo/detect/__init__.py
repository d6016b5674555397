"""Open-vocabulary detection: the interface and its backends, imported lazily by name.

    from openmoo.detect import make_detector
    det = make_detector("miniowl")                    # embedded, shipped weights
    det = make_detector("owlvit", model="/models/owlvit-base-patch32")
    res = det.detect(rgb, ["An image of a red soda can"])

Backends: ``oracle`` (ground truth from segmentation: build ``OracleDetector(seg, names)``),
``owlvit`` / ``owlv2`` (Hugging Face transformers, real weights from a folder or the hub cache),
``miniowl`` (the compact OWL-ViT-style detector trained here on simulator renders).
"""

from __future__ import annotations

from typing import Callable

from openmoo.detect.base import Detection, Detector, DetectorError, ImageQuery, QueryResult, strip_prompt
from openmoo.detect.oracle import OracleDetector, boxes_from_segmentation


def _owlvit(**kw):
    from openmoo.detect.owlvit import OwlViTDetector

    return OwlViTDetector(variant="owlvit", **kw)


def _owlv2(**kw):
    from openmoo.detect.owlvit import OwlViTDetector

    return OwlViTDetector(variant="owlv2", **kw)


def _miniowl(**kw):
    from openmoo.detect.miniowl import MiniOwlDetector

    return MiniOwlDetector.load(**kw)


DETECTORS: dict[str, Callable[..., Detector]] = {"owlvit": _owlvit, "owlv2": _owlv2, "miniowl": _miniowl}


def register_detector(name: str, factory: Callable[..., Detector]) -> None:
    if name in DETECTORS or name == "oracle":
        raise ValueError(f"detector {name!r} already registered")
    DETECTORS[name] = factory


def make_detector(name: str, **kwargs) -> Detector:
    if name == "oracle":
        raise DetectorError("the oracle needs the scene's segmentation: build OracleDetector(seg, descriptions)")
    try:
        factory = DETECTORS[name]
    except KeyError:
        raise DetectorError(f"unknown detector {name!r}; valid: oracle, {', '.join(DETECTORS)}") from None
    return factory(**kwargs)


__all__ = ["DETECTORS", "Detection", "Detector", "DetectorError", "ImageQuery", "OracleDetector", "QueryResult",
           "boxes_from_segmentation", "make_detector", "register_detector", "strip_prompt"]
