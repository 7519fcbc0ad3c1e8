"""Sub-framed capture renders a moving object closer to the truth at sub-frame times than synchronous
capture of the same animation (same array, same frame rate), measured against pyrender's ground truth."""

import numpy as np
import pytest

from froxwarp.motion import moving_object_errors
from froxwarp.scenes import render_classroom_video

FRAME_RATE = 6.0
TIMES = [1.0 + (j + 0.5) / 4 for j in range(4)]


def _globe_errors(pattern):
    """{hold: per-time mask errors} of the array-centre view for a capture with trigger pattern ``pattern``."""
    video = render_classroom_video(frames=2, frame_rate=FRAME_RATE, rows=4, cols=4, width=96, height=60,
                                   trigger_offsets=pattern, progress=False)
    target = video.cameras.reference.with_(position=np.zeros(3))  # the array centre: a novel view
    return moving_object_errors(video, ["globe"], target, TIMES, holds=("latest", True), device="cpu")


@pytest.fixture(scope="module")
def errors():
    out = {}
    for pattern in ("sync", "columns", "checkerboard"):
        for hold, errs in _globe_errors(pattern).items():
            out[(pattern, hold)] = errs
    return out


def test_staggered_capture_puts_the_moving_globe_closer_to_the_truth(errors):
    mean = {key: float(np.mean([e["centroid_px"] for e in errs])) for key, errs in errors.items()}
    iou = {key: float(np.mean([e["iou"] for e in errs])) for key, errs in errors.items()}
    # Measured (4×4 × 96×60, 6 fps, 4 sub-frame times; centroid error px / IoU):
    #   sync 1.18 / 0.64; columns 0.36 / 0.87 (hold=True 1.02 / 0.69); checkerboard 0.60 / 0.80 (hold=True
    #   1.12 / 0.67)
    assert mean[("columns", "latest")] <= 0.5 * mean[("sync", "latest")]
    assert mean[("checkerboard", "latest")] <= 0.75 * mean[("sync", "latest")]
    assert iou[("columns", "latest")] >= iou[("sync", "latest")] + 0.1
    # Synchronous capture has one slice per frame: holding the others changes nothing.
    assert mean[("sync", True)] == mean[("sync", "latest")]
    # Holding every group alike draws the globe's trail: no better than synchronous capture.
    assert mean[("columns", True)] >= 2 * mean[("columns", "latest")]
