"""The overlay registry: a new layer (its own module and one registry line) is drawn in the
streamed frames, listed in the legend and served by ``GET /api/meta``."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.render import OVERLAYS, render_view
from tests import test_api
from tests.overlay_crosshair import COLOUR
from tests.test_api import parse_parts, step
from tracker import TERMS

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

session = test_api.session  # the API tests' fixtures: a paused sim:A session, its client
client = test_api.client


def _green(rgb: np.ndarray) -> tuple[int, int, int, int] | None:
    """Bounding box (x0, y0, x1, y1) of the spring-green pixels (JPEG loss allowed)."""
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    mask = (
        (np.abs(r - COLOUR[0]) < 40) & (np.abs(g - COLOUR[1]) < 40) & (np.abs(b - COLOUR[2]) < 40)
    )
    ys, xs = np.nonzero(mask)
    if not len(xs):
        return None
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def _near(box: tuple[int, ...] | None, exact: tuple[int, ...]) -> bool:
    """``box`` within one pixel of ``exact`` (the JPEG blurs colour edges)."""
    return box is not None and max(abs(a - b) for a, b in zip(box, exact, strict=True)) <= 1


def _streamed(client: TestClient, query: str) -> np.ndarray:
    r = client.get(f"/api/stream/dominant.mjpg?frames=1&{query}")
    assert r.status_code == 200, r.text
    data = np.frombuffer(parse_parts(r.content)[0][2], np.uint8)
    return cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def test_a_new_layer_is_drawn_in_the_stream_with_the_sizes_of_params(
    client, session, crosshair_layer
) -> None:
    step(client, session, 3)
    assert "crosshair" in OVERLAYS.names()
    # 160x120 at scale 2, centre (79.5, 59.5): a 10-pixel region is image pixels 150..169, 110..129
    assert _near(_green(_streamed(client, "layers=crosshair")), (150, 110, 169, 129))
    client.patch("/api/params", json={"fixation_region": 16})
    assert _near(_green(_streamed(client, "layers=crosshair")), (144, 104, 175, 135))
    assert _green(_streamed(client, "layers=targets,fovea")) is None  # not asked: not drawn
    # every layer (the default) includes the new one, drawn over the others
    snap = session.latest()
    full = render_view(snap.frame.dominant, snap.result, session.params)
    assert _green(full) == (144, 104, 175, 135)
    assert (full[104:136, 144:176] == COLOUR).all()


def test_the_legend_and_api_meta_list_what_the_registry_holds(
    client, session, crosshair_layer
) -> None:
    r = client.get("/api/meta")
    assert r.status_code == 200
    body = r.json()
    assert body["terms"] == list(TERMS) == ["npix", "velocity", "density", "timer", "disparity"]
    names = [x["name"] for x in body["layers"]]
    assert names == list(OVERLAYS.names())
    assert names[:11] == [
        "fovea", "fixation", "test_window", "moving", "targets",
        "tags", "centroids", "velocity", "uncertainty", "epipolar", "registered",
    ]  # fmt: skip
    assert names[11:] == ["crosshair"]  # the registry line puts it last
    legend = {x["name"]: x["legend"] for x in body["layers"]}
    assert legend == OVERLAYS.legend(session.params)
    assert legend["crosshair"] == "spring green: the 10x10 region of fixation, filled"
    client.patch("/api/params", json={"fixation_region": 16, "band_rows": 9})
    legend = {x["name"]: x["legend"] for x in client.get("/api/meta").json()["layers"]}
    assert legend["crosshair"] == "spring green: the 16x16 region of fixation, filled"
    assert "(9 rows)" in legend["epipolar"]
    client.patch("/api/params", json={"l_ac": 0.2})
    legend = {x["name"]: x["legend"] for x in client.get("/api/meta").json()["layers"]}
    assert "L_ac = 0.2;" in legend["uncertainty"]


def test_without_the_registry_line_the_layer_is_unknown(client, session) -> None:
    assert "crosshair" not in OVERLAYS.names()
    r = client.get("/api/stream/dominant.mjpg?frames=1&layers=crosshair")
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "layers"
    assert "crosshair" not in [x["name"] for x in client.get("/api/meta").json()["layers"]]


def test_a_layer_name_is_taken_once(crosshair_layer) -> None:
    with pytest.raises(ValueError, match="'crosshair' exists already"):
        OVERLAYS.add(crosshair_layer)


def _one_target(bbox, velocity):
    from tracker import FrameResult, HeadCommand, HeadState, Target

    x0, y0, x1, y1 = bbox
    tg = Target(
        id=7,
        centroid=((x0 + x1) / 2, (y0 + y1) / 2),
        npix=20,
        density=0.5,
        bbox=bbox,
        velocity=velocity,
        disparity=None,
        disparity_v=None,
        occurrences=5,
        timer=5.0,
        terms={k: 0.0 for k in TERMS},
        raw={k: 0.0 for k in TERMS},
        interest=0.0,
        new=False,
    )
    return FrameResult(
        frame=1, t=0.04, processed=True, motion="static_search", targets=(tg,),
        selected_id=None, tracked_id=None, command=HeadCommand("hold"), reorientation=False,
        held=False, head=HeadState(), filtered_centroid=None, fixation_error=None,
        image_size=(160, 120), stage_ms={},
    )  # fmt: skip


def test_a_tag_under_the_frame_label_is_drawn_over_it() -> None:
    from tracker import Params

    img = np.full((120, 160), 128, np.uint8)
    res = _one_target((6, 6, 20, 20), (0.0, 0.0))  # its tag sits where the label is
    kw = dict(camera="dominant", layers=("tags",), scale=2)
    bare = render_view(img, res, Params(), **kw)
    labelled = render_view(img, res, Params(), label="frame 123456", **kw)
    tag = np.any(bare != 128, axis=2)  # the tag's pixels
    assert tag.sum() > 50
    assert np.array_equal(labelled[tag], bare[tag])  # every pixel of the tag shows


def test_the_uncertainty_ellipse_lies_along_u_and_v_with_the_half_lengths_of_l_ac() -> None:
    import dataclasses

    from tracker import Params
    from tracker.types import Uncertainty

    img = np.zeros((120, 160), np.uint8)
    base = _one_target((70, 50, 90, 70), (0.0, 0.0))  # centroid (80, 60)
    p = Params()  # L_ac 0.15: half-lengths sqrt(0.3 / lam): 2 px along u, 4 px along v

    def drawn(u: tuple[float, float]) -> tuple[float, float]:
        unc = Uncertainty(0.075, 0.01875, u, (-u[1], u[0]))
        tg = dataclasses.replace(base.targets[0], uncertainty=unc)
        res = dataclasses.replace(base, targets=(tg,))
        out = render_view(img, res, p, camera="dominant", layers=("uncertainty",), scale=4)
        ys, xs = np.nonzero(np.any(out > 0, axis=2))
        # half-extents about the centroid's pixel centre, in source pixels
        cx, cy = (80.5 * 4, 60.5 * 4)
        return (max(xs.max() - cx, cx - xs.min()) / 4, max(ys.max() - cy, cy - ys.min()) / 4)

    assert p.l_ac == 0.15
    wide, tall = drawn((1.0, 0.0)), drawn((0.0, 1.0))  # u along x, then along y
    assert wide == (pytest.approx(2.0, abs=0.5), pytest.approx(4.0, abs=0.5))
    assert tall == (pytest.approx(4.0, abs=0.5), pytest.approx(2.0, abs=0.5))
    # u at 30 degrees below the x axis (image y down): the farthest pixels lie along +-v,
    # 4 px away; the extent along u is 2 px
    a = math.radians(30.0)
    u = (math.cos(a), math.sin(a))
    unc = Uncertainty(0.075, 0.01875, u, (-u[1], u[0]))
    tg = dataclasses.replace(base.targets[0], uncertainty=unc)
    res = dataclasses.replace(base, targets=(tg,))
    out = render_view(img, res, p, camera="dominant", layers=("uncertainty",), scale=4)
    ys, xs = np.nonzero(np.any(out > 0, axis=2))
    dx, dy = xs - 80.5 * 4, ys - 60.5 * 4
    far = np.argmax(dx * dx + dy * dy)
    assert abs(dx[far] * -u[1] + dy[far] * u[0]) / 4 == pytest.approx(4.0, abs=0.5)
    assert abs(dx[far] * u[0] + dy[far] * u[1]) / 4 < 0.75  # not along u
    assert np.max(np.abs(dx * u[0] + dy * u[1])) / 4 == pytest.approx(2.0, abs=0.5)
    none = render_view(img, base, p, camera="dominant", layers=("uncertainty",), scale=4)
    assert not none.any()  # no Hessian (a new target): no ellipse


def test_the_velocity_arrow_shows_the_displacement_over_one_second() -> None:
    from app.render.layers.targets import VELOCITY_SPAN_S
    from tracker import Params

    img = np.zeros((120, 160), np.uint8)
    res = _one_target((70, 50, 90, 70), (15.0, 0.0))  # 15 px/s to the right
    out = render_view(img, res, Params(), camera="dominant", layers=("velocity",), scale=2)
    cols = np.nonzero(np.any(out > 0, axis=(0, 2)))[0]
    # from the centroid (80 px) to 80 + 15 px x 1 s, at scale 2
    assert VELOCITY_SPAN_S == 1.0
    assert cols.min() == pytest.approx(2 * 80.5, abs=3)  # pixel centres: (x + 0.5) x scale
    assert cols.max() == pytest.approx(2 * 95.5, abs=3)
