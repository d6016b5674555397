"""The oracle backend: ground-truth boxes from a segmentation image (an upper bound on any
detector, and what a GUI click resolves to). It takes a segmentation image and an index -> names
map, never the env."""

from __future__ import annotations

import numpy as np

from openmoo.detect.base import Detection, DetectorError, ImageQuery, Query, QueryResult, check_image, check_queries, strip_prompt

NAME = "oracle"
VERSION = "1"


def boxes_from_segmentation(seg: np.ndarray, indices: list[int]) -> list[tuple[float, float, float, float] | None]:
    """Pixel box (x0, y0, x1, y1) of each object index in ``seg`` (int, -1 background); None if absent."""
    out = []
    for i in indices:
        ys, xs = np.nonzero(seg == i)
        out.append(None if len(xs) == 0 else (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)))
    return out


class OracleDetector:
    """Text queries resolved by name: a query matches the object whose descriptions contain it."""

    name, version = NAME, VERSION

    def __init__(self, seg: np.ndarray, descriptions: dict[int, list[str]]):
        self.seg = np.asarray(seg)
        self.descriptions = {i: [d.lower() for d in ds] for i, ds in descriptions.items()}

    def detect(self, image: np.ndarray, queries: list[Query], top_k: int = 5) -> list[QueryResult]:
        image, queries = check_image(image), check_queries(queries)
        if image.shape[:2] != self.seg.shape:
            raise DetectorError(f"image {image.shape[:2]} and segmentation {self.seg.shape} differ in size")
        out = []
        for k, q in enumerate(queries):
            if isinstance(q, ImageQuery):
                raise DetectorError("the oracle resolves text queries only")
            want = strip_prompt(q).lower()
            r = QueryResult(k)
            for i, ds in self.descriptions.items():
                if want in ds:
                    box = boxes_from_segmentation(self.seg, [i])[0]
                    if box is not None:
                        r.detections.append(Detection(box, 1.0))
            r.detections = r.detections[:top_k]
            out.append(r)
        return out
