"""Which box a spatial or comparative reference means: pure numpy, no simulator, no detector.

    from openmoo.freeform import Reference
    from openmoo.spatial import resolve
    boxes = [(10, 60, 24, 80), (70, 58, 84, 79)]             # the soda cans the detector found, best first
    resolve(Reference("left"), boxes, image_size=(128, 128))  # -> 0 (index into boxes)
    resolve(Reference("left", ordinal=3), boxes, (128, 128))  # SpatialError: 3rd from the left, 2 found

Input: the ranked boxes of the bare description ("soda can"), made distinct first
(:func:`distinct`: a box overlapping a better one by IoU >= ``NMS_IOU`` is the same object), the
boxes of the anchor objects for near / far / between (their best box each), and for "other" the box
already chosen for the instruction's other object. Output: the index of the chosen box, or a
:class:`SpatialError` that says why the reference cannot be satisfied: never a guess. Two candidates
closer than ``TIE`` apart (in the measure the reference compares) are a tie and refused.

Geometry. In a square frame of the fixed head camera (openmoo/camera.py) each box's bottom centre
(where the object meets the table) is cast onto the table plane z = 0: left / right compare table x
(+x to the camera's right), front / back table y (front = nearest the camera and the robot, the
bottom of the image), near / far / between table distances, and sizes are the box's side length times
its depth (its size on the table, not in the image, where a near object looks bigger). Other frames
fall back to pixels (x, the box bottom, distances between centres, box area).
"""

from __future__ import annotations

import math

import numpy as np

from openmoo.camera import projection

NMS_IOU = 0.3  # boxes overlapping more than this are one object
TIE = {"left": 0.025, "right": 0.025, "front": 0.025, "back": 0.025, "near": 0.02, "far": 0.02, "between": 0.015}  # metres
SIZE_TIE = 1.15  # biggest / smallest: the chosen one at least this many times the next
PIXEL_TIE = 3.0  # pixels, where the frame is not the head camera's


class SpatialError(ValueError):
    """The reference cannot be satisfied in this image: too few objects, a tie, no anchor, ..."""


def iou(a, b) -> float:
    ax0, ay0, ax1, ay1 = a
    bx0, by0, bx1, by1 = b
    w, h = max(0.0, min(ax1, bx1) - max(ax0, bx0)), max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = w * h
    union = (ax1 - ax0) * (ay1 - ay0) + (bx1 - bx0) * (by1 - by0) - inter
    return inter / union if union > 0 else 0.0


def distinct(boxes: list, threshold: float = NMS_IOU) -> list:
    """Greedy non-maximum suppression: ``boxes`` best first, each kept unless it overlaps a kept one
    by more than ``threshold`` (IoU) or lies mostly inside one (the detector's patches of one object)."""
    kept: list = []
    for b in boxes:
        if all(iou(b, k) <= threshold and _inside(b, k) < 0.7 and _inside(k, b) < 0.7 for k in kept):
            kept.append(tuple(float(v) for v in b))
    return kept


def _inside(a, b) -> float:
    """The share of box a's area inside box b."""
    w, h = max(0.0, min(a[2], b[2]) - max(a[0], b[0])), max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    area = (a[2] - a[0]) * (a[3] - a[1])
    return w * h / area if area > 0 else 0.0


def table_point(box, image_size: int) -> np.ndarray:
    """The table point (x, y, m) under a box's bottom centre, seen by the head camera in an
    ``image_size`` square frame."""
    rot, pos, f = projection(image_size)
    u, v = (box[0] + box[2]) / 2, box[3]
    ray = rot.T @ np.array([(u - image_size / 2) / f, -(v - image_size / 2) / f, 1.0])
    if ray[2] >= -1e-9:  # at or above the horizon: no table there
        return np.array([np.nan, np.nan])
    t = -pos[2] / ray[2]
    return (pos + t * ray)[:2]


class _Frame:
    """Positions and sizes of boxes in the measure the references compare (table or pixels)."""

    def __init__(self, image_size):
        w, h = (image_size, image_size) if isinstance(image_size, (int, np.integer)) else image_size
        self.square = int(w) == int(h)
        self.size = int(w)

    def where(self, box) -> np.ndarray:
        """(x to the right, y away from the camera)."""
        if self.square:
            p = table_point(box, self.size)
            if np.isfinite(p).all():
                return p
        return np.array([(box[0] + box[2]) / 2, -float(box[3])])

    def tie(self, kind: str) -> float:
        return TIE[kind] if self.square else PIXEL_TIE

    def extent(self, box) -> float:
        side = math.sqrt(max(box[2] - box[0], 0.0) * max(box[3] - box[1], 0.0))
        if not self.square:
            return side
        rot, pos, f = projection(self.size)
        p = self.where(box)
        depth = float((np.array([p[0], p[1], 0.0]) - pos) @ rot[2])
        return side * depth / f


def _ordinal(n: int) -> str:
    return {1: "1st", 2: "2nd", 3: "3rd"}.get(n, f"{n}th")


def _rank(values: np.ndarray, ordinal: int, tie: float, what: str, name: str, descending: bool = False, ratio: bool = False) -> int:
    """The index of the ``ordinal``-th in order, refused when a neighbour in the order is within ``tie``."""
    order = np.argsort(-values if descending else values, kind="stable")
    if len(order) < ordinal:
        raise SpatialError(f"{what}: {len(order)} {name} found, so there is no {_ordinal(ordinal)}")
    k = ordinal - 1
    pick = values[order[k]]
    for j in (k - 1, k + 1):
        if 0 <= j < len(order):
            other = values[order[j]]
            close = (max(pick, other) / max(min(pick, other), 1e-9) < tie) if ratio else abs(pick - other) < tie
            if close:
                raise SpatialError(f"{what}: two {name} are level there ({pick:.3g} and {other:.3g}); say which another way")
    return int(order[k])


def resolve(reference, boxes: list, image_size, anchors: list | None = None, exclude=None, name: str = "objects") -> int:
    """The index into ``boxes`` (distinct boxes of the description, best first) that ``reference``
    (an :class:`openmoo.freeform.Reference`) means; ``anchors`` the anchor objects' boxes (one per
    anchor description, None where not found), ``exclude`` the box of the instruction's other object
    (for "other"); ``name`` the description, for messages. Raises :class:`SpatialError`."""
    kind, n = reference.kind, reference.ordinal
    what = f"{reference.phrase} ({name})"
    boxes = [tuple(float(v) for v in b) for b in boxes]
    if exclude is not None:
        boxes_left = [i for i, b in enumerate(boxes) if iou(b, exclude) <= NMS_IOU]
    else:
        boxes_left = list(range(len(boxes)))
    if kind == "other":
        if exclude is None:
            raise SpatialError(f"{what}: other than which? The instruction's other object was not resolved")
        if len(boxes_left) != 1:
            raise SpatialError(f"{what}: {len(boxes_left)} {name} found besides the one already chosen; 'the other' needs exactly one")
        return boxes_left[0]
    if not boxes_left:
        raise SpatialError(f"{what}: no {name} found")
    frame = _Frame(image_size)
    pts = np.array([frame.where(boxes[i]) for i in boxes_left])
    if kind in ("left", "right", "front", "back"):
        axis = 0 if kind in ("left", "right") else 1
        k = _rank(pts[:, axis], n, frame.tie(kind), what, name, descending=kind in ("right", "back"))
        return boxes_left[k]
    if kind in ("biggest", "smallest"):
        sizes = np.array([frame.extent(boxes[i]) for i in boxes_left])
        k = _rank(sizes, n, SIZE_TIE, what, name, descending=kind == "biggest", ratio=True)
        return boxes_left[k]
    need = 2 if kind == "between" else 1
    if anchors is None or len(anchors) != need:
        raise SpatialError(f"{what}: needs {need} anchor box(es), got {0 if anchors is None else len(anchors)}")
    for a, desc in zip(anchors, reference.anchors):
        if a is None:
            raise SpatialError(f"{what}: the {desc} it is placed by was not found")
    # a candidate that is the anchor itself ("the can next to the can") is not a candidate
    cand = [j for j, i in enumerate(boxes_left) if all(iou(boxes[i], a) <= NMS_IOU for a in anchors)]
    if not cand:
        raise SpatialError(f"{what}: no {name} found apart from the {' and the '.join(reference.anchors)}")
    anchor_pts = [frame.where(a) for a in anchors]
    if kind in ("near", "far"):
        d = np.linalg.norm(pts[cand] - anchor_pts[0], axis=1)
        k = _rank(d, 1, frame.tie(kind), what, name, descending=kind == "far")
        return boxes_left[cand[k]]
    a, b = anchor_pts
    ab = b - a
    length = float(np.linalg.norm(ab))
    if length < 1e-9:
        raise SpatialError(f"{what}: the {reference.anchors[0]} and the {reference.anchors[1]} are at the same place")
    rel = pts[cand] - a
    t = rel @ ab / length**2
    off = np.abs(rel[:, 0] * ab[1] - rel[:, 1] * ab[0]) / length
    inside = [j for j in range(len(cand)) if 0.0 < t[j] < 1.0]
    if not inside:
        raise SpatialError(f"{what}: no {name} lies between the {reference.anchors[0]} and the {reference.anchors[1]}")
    k = _rank(off[inside], 1, frame.tie("between"), what, name)
    return boxes_left[cand[inside[k]]]


__all__ = ["NMS_IOU", "SIZE_TIE", "TIE", "SpatialError", "distinct", "iou", "resolve", "table_point"]
