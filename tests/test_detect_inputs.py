"""Bad input to every detector entry point: a DetectorError (a ValueError) that names the problem
and the fix before anything reaches a model, or a defined result; never a crash deep inside."""

import numpy as np
import pytest
from test_detect import _check_contract, tiny_owl  # noqa: F401  (tiny_owl is a fixture)

from openmoo.detect import DetectorError, ImageQuery, OracleDetector, first_frame_boxes, make_detector
from openmoo.detect.base import MAX_IMAGE_PX

RGB = np.zeros((64, 64, 3), np.uint8)
Q = ["red soda can"]

# name -> (image, queries, words the error must contain: the problem and the fix)
BAD = {
    "no queries": (RGB, [], ["no queries given", "at least one description"]),
    "a single string": (RGB, "red soda can", ["not a single query", "[query]"]),
    "empty query": (RGB, [""], ["empty text query", "description"]),
    "blank query": (RGB, ["   "], ["empty text query"]),
    "prompt form alone": (RGB, ["An image of a "], ["empty text query"]),
    "10,000-character query": (RGB, ["x" * 10_000], ["longer than 120 characters", "10,000", "shorten it"]),
    "None query": (RGB, [None], ["query 0 is a NoneType", "string or an ImageQuery"]),
    "bytes query": (RGB, [b"red can"], ["query 0 is a bytes", "decode"]),
    "grey (H, W) image": (np.zeros((64, 64), np.uint8), Q, ["grey (H, W)", "np.repeat"]),
    "RGBA (H, W, 4) image": (np.zeros((64, 64, 4), np.uint8), Q, ["RGBA", "image[..., :3]"]),
    "one channel (H, W, 1)": (np.zeros((64, 64, 1), np.uint8), Q, ["one channel", "np.repeat"]),
    "a batch (N, H, W, 3)": (np.zeros((2, 64, 64, 3), np.uint8), Q, ["(2, 64, 64, 3)", "one image at a time"]),
    "float64 image": (np.zeros((64, 64, 3)), Q, ["dtype float64", "* 255).round().astype(np.uint8)"]),
    "int16 image": (np.zeros((64, 64, 3), np.int16), Q, ["dtype int16", "np.clip(image, 0, 255).astype(np.uint8)"]),
    "NaN image": (np.full((64, 64, 3), np.nan, np.float32), Q, ["12288 NaN or infinite values", "fix the pixels"]),
    "1x1 image": (np.zeros((1, 1, 3), np.uint8), Q, ["too small: 1 x 1", "at least 8 pixels"]),
    "too large image": (np.zeros((MAX_IMAGE_PX + 1, 8, 3), np.uint8), Q, ["too large", "resize it first"]),
    "a list, not an array": ([[0, 0, 0]], Q, ["got a list", "np.asarray"]),
    "NaN exemplar": (RGB, [ImageQuery(np.full((8, 8, 3), np.nan))], ["image query 0", "NaN"]),
    "RGBA exemplar": (RGB, [ImageQuery(np.zeros((8, 8, 4), np.uint8))], ["image query 0", "RGBA"]),
    "1x1 exemplar": (RGB, [ImageQuery(np.zeros((1, 1, 3), np.uint8))], ["image query 0", "too small"]),
}
TEXT_ONLY = {"oracle", "first_frame_boxes(oracle)"}  # the oracle refuses image queries for their own reason


@pytest.fixture(scope="module")
def miniowl():
    return make_detector("miniowl")


def _call(entry: str, image, queries, request):
    seg = np.full(np.shape(image)[:2] if np.ndim(image) >= 2 else (1, 1), -1, np.int32)
    if entry == "miniowl":
        return request.getfixturevalue("miniowl").detect(image, queries)
    if entry == "owlvit":
        return request.getfixturevalue("tiny_owl").detect(image, queries)
    if entry == "oracle":
        return OracleDetector(seg, {0: ["red soda can"]}).detect(image, queries)
    if entry == "first_frame_boxes(miniowl)":
        return first_frame_boxes(request.getfixturevalue("miniowl"), image, queries)
    return first_frame_boxes("oracle", image, queries, seg=seg)


ENTRIES = ["miniowl", "owlvit", "oracle", "first_frame_boxes(miniowl)", "first_frame_boxes(oracle)"]


@pytest.mark.parametrize("entry", ENTRIES)
@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_a_named_value_error(entry, case, request):
    image, queries, words = BAD[case]
    if entry in TEXT_ONLY and any(isinstance(q, ImageQuery) for q in queries):
        pytest.skip("the oracle takes text queries only")
    with pytest.raises(ValueError) as err:
        _call(entry, image, queries, request)
    assert isinstance(err.value, DetectorError)
    for w in words:
        assert w in str(err.value), (case, str(err.value))


@pytest.mark.parametrize("entry", ENTRIES)
def test_a_huge_image_gives_boxes_in_its_own_pixels(entry, request):
    """Defined result: a 4000 x 4000 frame is resized by the backend (miniowl: to 128 x 128) and
    the boxes come back in the frame's pixels."""
    image = np.random.default_rng(0).integers(0, 256, (4000, 4000, 3), dtype=np.uint8)
    if entry in ("oracle", "first_frame_boxes(oracle)"):
        seg = np.full((4000, 4000), -1, np.int32)
        seg[1000:1200, 3000:3100] = 0
        res = (OracleDetector(seg, {0: ["red soda can"]}).detect(image, Q) if entry == "oracle"
               else first_frame_boxes("oracle", image, Q, seg=seg))
        box = res[0].best.box_xyxy if entry == "oracle" else res[0]
        assert box == (3000, 1000, 3100, 1200)
        return
    if entry.startswith("first_frame_boxes"):
        boxes = first_frame_boxes(request.getfixturevalue("miniowl"), image, Q + ["blue bowl"])
        assert len(boxes) == 2 and all(b is None or 0 <= b[0] <= b[2] <= 4000 for b in boxes)
        return
    res = _call(entry, image, Q + ["blue bowl"], request)
    _check_contract(res, 2, 4000, 4000)


def test_strided_and_read_only_frames_are_accepted(miniowl):
    frame = np.random.default_rng(1).integers(0, 256, (128, 256, 3), dtype=np.uint8)[:, ::2]
    frame.setflags(write=False)
    _check_contract(miniowl.detect(frame, Q), 1, 128, 128)
    crop = frame[10:40:2, 10:40]
    _check_contract(miniowl.detect(frame, [ImageQuery(crop)]), 1, 128, 128)


def test_oracle_segmentation_must_match_the_image():
    with pytest.raises(DetectorError, match=r"size of the image \(64, 64\)"):
        first_frame_boxes("oracle", RGB, Q, seg=np.zeros((32, 32), np.int32))
    with pytest.raises(DetectorError, match="integer"):
        first_frame_boxes("oracle", RGB, Q, seg=np.zeros((64, 64), np.float32))
