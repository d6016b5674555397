"""The detector interface: text or image queries in, ranked boxes (or an explicit not-found) out.

    det = make_detector("miniowl")
    results = det.detect(rgb, ["An image of a red soda can", ImageQuery(crop)])
    results[0].best.box_xyxy, results[0].found

Boxes are (x0, y0, x1, y1) in pixels of the image given. A query with nothing above the
detector's threshold gives ``found == False`` and no detections: callers must handle it (the mask
never silently becomes empty).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Union

import numpy as np

MAX_QUERY_CHARS = 120
PROMPT_PREFIX = "An image of a "


MIN_EXEMPLAR_PX, MAX_EXEMPLAR_PX = 4, 2048  # an exemplar file's sides: a few pixels of object at least, no photo mosaic


@dataclass(frozen=True)
class ImageQuery:
    """An exemplar crop of the object (uint8 h x w x 3), e.g. from another scene: the paper's image-query modality."""

    image: np.ndarray
    name: str = "image query"

    @classmethod
    def from_file(cls, path: str | Path) -> ImageQuery:
        """An exemplar from an image file (PNG, JPEG, ...), named after the file; transparent pixels
        become the neutral grey the detector pastes exemplars on. Errors name the file."""
        from PIL import Image

        p = Path(path)
        try:
            with Image.open(p) as im:
                if not all(MIN_EXEMPLAR_PX <= side <= MAX_EXEMPLAR_PX for side in im.size):
                    raise DetectorError(f"{str(p)!r} is {im.size[0]} x {im.size[1]} pixels; an exemplar crop has sides of "
                                        f"{MIN_EXEMPLAR_PX} to {MAX_EXEMPLAR_PX} pixels (crop the image to the object)")
                im = im.convert("RGBA")
                grey = Image.new("RGBA", im.size, (128, 128, 128, 255))
                rgb = np.asarray(Image.alpha_composite(grey, im).convert("RGB"))
        except FileNotFoundError:
            raise DetectorError(f"{str(p)!r}: no such file") from None
        except OSError as e:  # PIL's UnidentifiedImageError, a folder, a truncated file
            raise DetectorError(f"{str(p)!r} is not an image PIL can read (PNG, JPEG, ...): {e}") from None
        return cls(np.ascontiguousarray(rgb), p.name)


Query = Union[str, ImageQuery]


@dataclass(frozen=True)
class Detection:
    box_xyxy: tuple[float, float, float, float]
    score: float

    @property
    def centre(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box_xyxy
        return (x0 + x1) / 2, (y0 + y1) / 2


@dataclass
class QueryResult:
    query: int  # index into the queries given
    detections: list[Detection] = field(default_factory=list)  # best first

    @property
    def found(self) -> bool:
        return bool(self.detections)

    @property
    def best(self) -> Detection | None:
        return self.detections[0] if self.detections else None


class Detector(Protocol):
    name: str
    version: str

    def detect(self, image: np.ndarray, queries: list[Query]) -> list[QueryResult]: ...


class DetectorError(ValueError):
    pass


def check_image(image: np.ndarray, min_size: int = 8) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        got = f"{type(image).__name__} {getattr(image, 'dtype', '')} {getattr(image, 'shape', '')}"
        raise DetectorError(f"image must be a uint8 numpy array of shape (H, W, 3), got {got}")
    if min(image.shape[:2]) < min_size:
        raise DetectorError(f"image too small: {image.shape[:2]}")
    return image


def check_queries(queries: list[Query]) -> list[Query]:
    if isinstance(queries, (str, ImageQuery)):
        raise DetectorError("queries must be a list (of strings or ImageQuery), not a single query")
    if not queries:
        raise DetectorError("no queries given")
    for q in queries:
        if isinstance(q, str):
            if not q.strip():
                raise DetectorError("empty text query")
            if len(q) > MAX_QUERY_CHARS:
                raise DetectorError(f"text query longer than {MAX_QUERY_CHARS} characters: {q[:40]!r}...")
        elif isinstance(q, ImageQuery):
            check_image(q.image, min_size=2)
        else:
            raise DetectorError(f"a query is a string or an ImageQuery, got {type(q).__name__}")
    return queries


def strip_prompt(text: str) -> str:
    """'An image of a red soda can' -> 'red soda can' (queries may come with or without the prompt form)."""
    t = text.strip()
    for p in (PROMPT_PREFIX, "an image of a ", "An image of an ", "an image of an "):
        if t.startswith(p):
            return t[len(p) :]
    return t
