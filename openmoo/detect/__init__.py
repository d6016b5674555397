"""Open-vocabulary detection: the interface and its backends, imported lazily by name.

    from openmoo.detect import make_detector
    det = make_detector("miniowl")                    # embedded, shipped weights
    det = make_detector("owlvit", model="/models/owlvit-base-patch32")
    res = det.detect(rgb, ["An image of a red soda can"])

Backends: ``oracle`` (ground truth from segmentation: build ``OracleDetector(seg, names)``),
``owlvit`` / ``owlv2`` (Hugging Face transformers, real weights from a folder or the hub cache),
``miniowl`` (the compact OWL-ViT-style detector trained here on simulator renders, version 4;
``miniowl-v2`` its previous version, ``miniowl-v5`` its next, trained with recoloured catalog shapes,
whose masks the shipped MOO trains and acts with).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from openmoo.detect.base import Detection, Detector, DetectorError, ImageQuery, QueryResult, check_image, check_queries, strip_prompt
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


def _miniowl_v2(**kw):
    from openmoo.detect.miniowl import SHIPPED_V2, MiniOwlDetector, shipped_folder

    return MiniOwlDetector.load(path=shipped_folder(SHIPPED_V2), **kw)


def _miniowl_v5(**kw):
    from openmoo.detect.miniowl import SHIPPED_V5, MiniOwlDetector, shipped_folder

    return MiniOwlDetector.load(path=shipped_folder(SHIPPED_V5), **kw)


# miniowl: version 4, the default (VIMA-like's masks); miniowl-v2 the version before it; miniowl-v5 the
# next one (better zero-shot; the shipped MOO trains and acts with it, as its checkpoint records)
DETECTORS: dict[str, Callable[..., Detector]] = {"owlvit": _owlvit, "owlv2": _owlv2, "miniowl": _miniowl, "miniowl-v2": _miniowl_v2,
                                                 "miniowl-v5": _miniowl_v5}


def register_detector(name: str, factory: Callable[..., Detector]) -> None:
    if name in DETECTORS or name == "oracle":
        raise ValueError(f"detector {name!r} already registered")
    DETECTORS[name] = factory


def make_detector(name: str, **kwargs) -> Detector:
    """A backend by name, or a miniowl weights folder (a run of `moo train-detector`) by its path."""
    if name == "oracle":
        raise DetectorError("the oracle needs the scene's segmentation: build OracleDetector(seg, descriptions)")
    if name not in DETECTORS and Path(name).is_dir():
        return _miniowl(path=name, **kwargs)
    try:
        factory = DETECTORS[name]
    except KeyError:
        raise DetectorError(f"unknown detector {name!r}; valid: oracle, {', '.join(DETECTORS)}, or a miniowl weights folder") from None
    return factory(**kwargs)


_CACHE: dict[str, Detector] = {}


def get_detector(name: str) -> Detector:
    """A shared instance per backend name (weights load once per process)."""
    if name not in _CACHE:
        _CACHE[name] = make_detector(name)
    return _CACHE[name]


def first_frame_boxes(detector: str | Detector, rgb, queries: list[str | ImageQuery], seg=None) -> list:
    """Best box per query in the first frame (None where not found): object descriptions (asked in
    the paper's prompt form) or exemplar crops (:class:`ImageQuery`), in one detector call.
    ``detector="oracle"`` reads ``seg`` (object i of the instruction = segmentation index i) and
    takes descriptions only: it cannot tell what an exemplar shows."""
    from openmoo.instruction import detector_prompt

    rgb, queries = check_image(rgb), check_queries(queries)  # before the prompt form is added: a None is not "An image of a None"
    if detector == "oracle":
        if seg is None:
            raise DetectorError("the oracle needs the segmentation image")
        seg = np.asarray(seg)
        if seg.shape != rgb.shape[:2] or seg.dtype.kind not in "iu":
            raise DetectorError(f"the segmentation must be an integer (H, W) array the size of the image {rgb.shape[:2]}, "
                                f"got {seg.dtype} {seg.shape}")
        if any(isinstance(q, ImageQuery) for q in queries):
            raise DetectorError("the oracle resolves text queries only; image queries need a learned detector (miniowl, owlvit, owlv2)")
        return boxes_from_segmentation(seg, list(range(len(queries))))
    det = get_detector(detector) if isinstance(detector, str) else detector
    results = det.detect(rgb, [q if isinstance(q, ImageQuery) else detector_prompt(q) for q in queries])
    return [r.best.box_xyxy if r.found else None for r in results]


def detector_tag(detector: str | Detector) -> str:
    """name-version, for caches of detections."""
    if detector == "oracle":
        from openmoo.detect import oracle

        return f"{oracle.NAME}-{oracle.VERSION}"
    det = get_detector(detector) if isinstance(detector, str) else detector
    return f"{det.name}-{det.version}"


__all__ = ["DETECTORS", "Detection", "Detector", "DetectorError", "ImageQuery", "OracleDetector", "QueryResult",
           "boxes_from_segmentation", "detector_tag", "first_frame_boxes", "get_detector", "make_detector", "register_detector",
           "strip_prompt"]
