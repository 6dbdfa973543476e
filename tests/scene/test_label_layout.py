"""The in-scene labels at the default camera: their screen boxes, computed from the camera's projection
and viser's label size rules (app/scene/labels.py), never overlap and stay inside the view — for any state
the loop can deliver, in the narrowest view the scene is shown in (NARROW_VIEW_PX) and in the views
measured in headless Chromium (the canvas viser draws on: the iframe or the tab less the 40 px strip of
its minimised panel):

    dashboard window   iframe      canvas       stand-alone tab canvas
    1024 × 768         300 × 300   260 × 300    984 × 768
    1280 × 800         372 × 372   332 × 372    1240 × 800
    1440 × 900         372 × 372   332 × 372    1400 × 900
    1920 × 1080        432 × 432   392 × 432    1880 × 1080
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.scene import labels, view
from controller import Simulator, load_scenario

MARGIN_PX = 1.0  # boxes must keep at least this far apart


def _snapshot(**override: Any) -> dict[str, Any]:
    sim = Simulator(load_scenario("demo"))
    for _ in range(50):
        sim.step()
    snap = sim.snapshot()
    snap.update(run="running", alarms=[])
    snap.update(override)
    return snap


BASE = _snapshot()


def overlapping(boxes: dict[str, tuple[float, float, float, float]]) -> list[tuple[str, str]]:
    m = MARGIN_PX
    return [(a, b) for (a, p), (b, q) in itertools.combinations(boxes.items(), 2)
            if p[0] < q[2] + m and q[0] < p[2] + m and p[1] < q[3] + m and q[1] < p[3] + m]  # fmt: skip


def boxes_for(snap: dict[str, Any], width_px: float, height_px: float) -> dict[str, tuple[float, ...]]:
    v = view.compute_view(snap, view.DEFAULT_EXAGGERATION)
    return {s.key: labels.label_box_px(s, width_px, height_px) for s in labels.label_specs(v) if s.visible}


def test_projection_of_the_default_camera() -> None:
    w, h = 400.0, 300.0
    x, y, depth = labels.project_px(labels.CAMERA_LOOK_AT, w, h)
    eye, look = np.asarray(labels.CAMERA_POSITION), np.asarray(labels.CAMERA_LOOK_AT)
    assert (x, y) == pytest.approx((w / 2, h / 2))
    assert depth == pytest.approx(float(np.linalg.norm(look - eye)))
    # a point at the top edge of the field of view (vertical fov) projects to the top of the view
    for ndc in ((0.0, 1.0), (-1.0, -1.0), (0.3, -0.7)):
        p = labels.unproject(*ndc, 2.0, aspect=w / h)
        assert labels.project_px(p, w, h)[:2] == pytest.approx(((ndc[0] + 1) / 2 * w, (1 - ndc[1]) / 2 * h))
    top = labels.unproject(0.0, 1.0, 1.0)
    fwd = (look - eye) / np.linalg.norm(look - eye)
    ray = np.asarray(top) - eye
    angle = math.acos(float(np.dot(ray, fwd)) / float(np.linalg.norm(ray)))
    assert angle == pytest.approx(labels.CAMERA_FOV_RAD / 2)


def test_label_box_follows_the_anchor_and_the_text() -> None:
    spec = labels.LabelSpec("k", "abcd", labels.CAMERA_LOOK_AT, 1.0, "top-left")
    left, top, right, bottom = labels.label_box_px(spec, 200, 200)
    assert (left, top) == pytest.approx((100, 100))
    em = labels.LABEL_EM_PX
    pad = labels.LABEL_PAD_LINES * labels.LABEL_LINE_EM * em
    assert right - left == pytest.approx(4 * labels.LABEL_CHAR_EM * em + pad)
    assert bottom - top == pytest.approx(labels.LABEL_LINE_EM * em + pad)
    big = labels.LabelSpec("k", "abcd", labels.CAMERA_LOOK_AT, 2.0, "bottom-right")
    b = labels.label_box_px(big, 200, 200)
    assert (b[2], b[3]) == pytest.approx((100, 100)) and b[2] - b[0] == pytest.approx(2 * (right - left))


WORST = [  # the longest texts each label can carry
    dict(
        run="fault",
        saturated=True,
        slide_um=-200.0,
        command_um=-200.0,
        axis_um=-300.0,
        force_n=999.99,
        reference_n=999.99,
        x_mm=999.9,
        ap_mm=12.34,
        ae_mm=1.234,
        mode="robust",
        alarms=[{"kind": "lagging_loop", "message": "m" * 120, "active": True, "acknowledged": False}],
        vibration={"structure": True, "x_um": -99.99, "y_um": 99.99, "towards_material_um": -99.99},
    ),
    dict(run="paused", saturated=True, slide_um=200.0, command_um=200.0, axis_um=300.0, force_n=float("nan")),
    dict(slide_um=0.0, command_um=0.0, alarms=[]),
]


MEASURED_VIEWS = [
    (260.0, 300.0),
    (332.0, 372.0),
    (392.0, 432.0),  # embedded in the dashboard
    (984.0, 768.0),
    (1240.0, 800.0),
    (1400.0, 900.0),
    (1880.0, 1080.0),
]  # its own tab


def test_the_narrowest_view_is_narrower_and_smaller_than_every_measured_one() -> None:
    w0, h0 = labels.NARROW_VIEW_PX
    for w, h in MEASURED_VIEWS:
        assert h >= h0 and w / h >= w0 / h0, (w, h)


@pytest.mark.parametrize("override", WORST)
@pytest.mark.parametrize("size", [labels.NARROW_VIEW_PX, *MEASURED_VIEWS])
def test_no_label_overlaps_another_at_the_default_camera(
    override: dict[str, Any], size: tuple[float, float]
) -> None:
    boxes = boxes_for({**BASE, **override}, *size)
    assert len(boxes) >= 12
    assert overlapping(boxes) == []
    w, h = size
    for key, (left, top, right, bottom) in boxes.items():
        assert left >= 0 and top >= 0 and right <= w and bottom <= h, (key, size)


@settings(max_examples=150, deadline=None)
@given(
    slide=st.floats(-200, 200), command=st.floats(-200, 200), axis=st.floats(-300, 300),
    force=st.floats(0, 999), ref=st.floats(0, 999), x=st.floats(0, 999), alarm=st.booleans(),
    height=st.floats(labels.NARROW_VIEW_PX[1], 1440), widen=st.floats(1.0, 2.5),
)  # fmt: skip
def test_no_overlap_for_any_state_in_any_view_at_least_as_large_as_the_narrowest(
    slide: float, command: float, axis: float, force: float, ref: float, x: float, alarm: bool,
    height: float, widen: float,
) -> None:  # fmt: skip
    alarms = [{"kind": "fault", "message": "dynamometer dropout", "active": True}] if alarm else []
    snap = {**BASE, "slide_um": slide, "command_um": command, "axis_um": axis, "force_n": force,
            "reference_n": ref, "x_mm": x, "alarms": alarms}  # fmt: skip
    w0, h0 = labels.NARROW_VIEW_PX
    width = height * w0 / h0 * widen
    for size in (labels.NARROW_VIEW_PX, (width, height)):
        boxes = boxes_for(snap, *size)
        assert overlapping(boxes) == [], size
        for key, (left, top, right, bottom) in boxes.items():
            assert left >= 0 and top >= 0 and right <= size[0] and bottom <= size[1], (key, size)
