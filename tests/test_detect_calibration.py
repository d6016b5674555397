"""Per-query calibration of miniowl (off as shipped): z-scores against reference scenes."""

import numpy as np
import pytest

from openmoo.detect import DetectorError, make_detector


def test_reference_calibration_z_scores_queries_and_turns_off_again():
    from openmoo.detect.training.bench import reference_images

    det = make_detector("miniowl")
    refs = reference_images(4)
    frame = refs[0]
    queries = ["An image of a red soda can", "An image of a purple eggplant"]
    raw = det.detect(frame, queries)
    assert det.threshold == 0.0 and det._reference is None  # the shipped default
    try:
        det.set_reference(refs[1:])
        cal = det.detect(frame, queries)
        # the ranking of patches (so the best box) is the same; only scores and found / not found move
        for a, b in zip(raw, cal):
            if a.found and b.found:
                assert a.best.box_xyxy == b.best.box_xyxy
        with pytest.raises(DetectorError, match="at least one image"):
            det.set_reference([])
        with pytest.raises(DetectorError, match="reference image 0"):
            det.set_reference([np.zeros((8, 8), np.uint8)])
    finally:
        det.set_reference(None)
    again = det.detect(frame, queries)
    assert [r.found for r in again] == [r.found for r in raw]


def test_sweep_with_references_restores_the_detector():
    from openmoo.detect.miniowl import MiniOwlDetector
    from openmoo.detect.training.bench import threshold_sweep

    det = MiniOwlDetector.load()
    rows = threshold_sweep(det, [0.0, 2.0], scenes=2, progress=False, references=2)
    assert det._reference is None and det.threshold == 0.0
    assert {"absent_rejected", "generated_object", "generated_absent_rejected"} <= set(rows[0])
    assert rows[0]["absent_rejected"] <= rows[1]["absent_rejected"]
