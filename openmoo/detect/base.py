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

    def detect(self, image: np.ndarray, queries: list[Query], top_k: int = 5) -> list[QueryResult]:
        """Ranked boxes per query, at most ``top_k`` of them (backends may keep fewer)."""
        ...


class DetectorError(ValueError):
    pass


MIN_IMAGE_PX = 8  # below this a frame shows no object a detector could find
MAX_IMAGE_PX = 8192  # larger frames are refused (resize them first); up to this they are resized by the backend


def check_image(image, min_size: int = MIN_IMAGE_PX, what: str = "image") -> np.ndarray:
    """The image as a C-contiguous uint8 (H, W, 3) array, or a DetectorError (a ValueError) that names
    what is wrong and how to convert it. Images of any size from ``min_size`` to MAX_IMAGE_PX pixels a
    side are accepted: each backend resizes to its own input and returns boxes in the given image's
    pixels (miniowl: 128 x 128, so a 4000 x 4000 frame costs a resize, then the usual 6 ms)."""
    if not isinstance(image, np.ndarray):
        fix = "np.asarray(im.convert('RGB'))" if type(image).__module__.startswith("PIL") else "np.asarray(image, np.uint8)"
        raise DetectorError(f"{what} must be a uint8 numpy array of shape (H, W, 3), got a {type(image).__name__}; convert it: {fix}")
    shape = tuple(image.shape)
    if image.ndim == 2:
        raise DetectorError(f"{what} must be a uint8 numpy array of shape (H, W, 3), got a grey (H, W) image {shape}; "
                            "make it RGB: np.repeat(image[..., None], 3, axis=2)")
    if image.ndim != 3 or image.shape[2] not in (1, 3, 4):
        hint = "; give one image at a time" if image.ndim == 4 else ""
        raise DetectorError(f"{what} must be a uint8 numpy array of shape (H, W, 3), got shape {shape}{hint}")
    if image.shape[2] == 4:
        raise DetectorError(f"{what} must be a uint8 numpy array of shape (H, W, 3), got an RGBA image {shape}; drop the alpha "
                            "channel (image[..., :3]) or composite it onto a background first")
    if image.shape[2] == 1:
        raise DetectorError(f"{what} must be a uint8 numpy array of shape (H, W, 3), got one channel {shape}; "
                            "make it RGB: np.repeat(image, 3, axis=2)")
    if image.dtype != np.uint8:
        if image.dtype.kind in "fc" and not np.isfinite(image).all():
            bad = int((~np.isfinite(image)).sum())
            raise DetectorError(f"{what} has {bad} NaN or infinite values ({image.dtype}); a detector needs a uint8 (H, W, 3) "
                                "frame: fix the pixels, then convert (np.clip(image, 0, 255).astype(np.uint8))")
        if image.dtype.kind == "f":
            fix = "(np.clip(image, 0, 1) * 255).round().astype(np.uint8) for values in [0, 1], np.clip(image, 0, 255).astype(np.uint8) for 0-255"
        elif image.dtype.kind in "iub":
            fix = "np.clip(image, 0, 255).astype(np.uint8)"
        else:
            fix = "an array of numbers 0-255 as np.uint8"
        raise DetectorError(f"{what} must be a uint8 numpy array of shape (H, W, 3), got dtype {image.dtype}; convert it: {fix}")
    h, w = image.shape[:2]
    if min(h, w) < min_size:
        raise DetectorError(f"{what} too small: {h} x {w} pixels; it must have at least {min_size} pixels a side "
                            "(pass the whole camera frame)")
    if max(h, w) > MAX_IMAGE_PX:
        raise DetectorError(f"{what} too large: {h} x {w} pixels; at most {MAX_IMAGE_PX} a side: resize it first "
                            "(PIL: Image.fromarray(image).resize((w // k, h // k)))")
    return np.ascontiguousarray(image)


def check_queries(queries) -> list[Query]:
    """The queries as a list, or a DetectorError naming the bad one (by its index) and the fix.
    A text query is a description of 1 to MAX_QUERY_CHARS characters (the prompt form "An image of a "
    does not count); an ImageQuery's crop passes :func:`check_image` with 2 pixels a side at least."""
    if isinstance(queries, (str, ImageQuery)):
        raise DetectorError("queries must be a list (of strings or ImageQuery), not a single query: wrap it, [query]")
    if not isinstance(queries, (list, tuple)):
        raise DetectorError(f"queries must be a list of strings or ImageQuery, got a {type(queries).__name__}")
    if not queries:
        raise DetectorError("no queries given: pass a list of at least one description (e.g. ['red soda can']) or ImageQuery")
    out: list[Query] = []
    for k, q in enumerate(queries):
        if isinstance(q, str):
            text = strip_prompt(q)
            if not text:
                raise DetectorError(f"empty text query (query {k}: {q!r}); give the object's description, e.g. 'red soda can'")
            if len(text) > MAX_QUERY_CHARS:
                raise DetectorError(f"text query {k} longer than {MAX_QUERY_CHARS} characters ({len(text):,}): {text[:40]!r}...; "
                                    "a query describes one object in a few words ('red soda can'): shorten it")
        elif isinstance(q, ImageQuery):
            q = ImageQuery(check_image(q.image, min_size=2, what=f"image query {k} ({q.name})"), q.name)
        else:
            fix = ": decode it (q.decode())" if isinstance(q, bytes) else ""
            raise DetectorError(f"query {k} is a {type(q).__name__}; a query is a string or an ImageQuery{fix}")
        out.append(q)
    return out


def strip_prompt(text: str) -> str:
    """'An image of a red soda can' -> 'red soda can' (queries may come with or without the prompt form)."""
    t = text.strip()
    for p in (PROMPT_PREFIX, "an image of a ", "An image of an ", "an image of an "):
        if t.startswith(p) or t == p.rstrip():  # the prompt form alone describes nothing: ""
            return t[len(p) :].strip()
    return t
