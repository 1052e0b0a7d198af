"""The camera's equations (eq. 1-17) on hand-computed values; the core stays pure."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from occfuse.core.grid import GridSpec
from occfuse.core.mapping import LogOddsMap, logit
from occfuse.core.sensors.camera.geometry import (
    CameraGeometry,
    FloorParams,
    PaperDistortion,
    base_to_paper,
    build_floor_lookup,
    floor_from_pinhole,
    image_to_paper,
    mount_from_optical,
    paper_to_base,
    paper_to_world,
)
from occfuse.core.sensors.camera.model import (
    CameraRangeModel,
    beam_logodds,
    fit_xi,
    integrate_beams,
    xi_exact,
)
from occfuse.core.sensors.camera.profiles import (
    GaussianProfile,
    HistogramProfile,
    accumulate,
    bin_index,
    compile_profile,
    flat_bins,
    hue_difference,
    occupancy_image,
)
from occfuse.core.sensors.camera.visibility import (
    VisibilityParams,
    beam_ranges,
    first_run,
    post_process,
)
from occfuse.sim.camera.model import CameraModel
from occfuse.sim.camera.pattern import calibration_truth
from occfuse.sim.world import CameraSpec, Distortion, Mount

PKG = Path(__file__).resolve().parents[2] / "occfuse"
SPEC = CameraSpec(mount=Mount(0.1, 0.05, 0.75, 0.1), distortion=Distortion(p1=8e-7))


def truth_geometry(spec: CameraSpec = SPEC) -> CameraGeometry:
    t = calibration_truth(spec)
    p = t["paper"]
    fp = FloorParams(p["delta_u"], p["delta_v"], p["X"], p["Y"], p["xcam"], p["ycam"], p["alpha"])
    return CameraGeometry(
        t["width"], t["height"], PaperDistortion(t["uc"], t["vc"], t["p1"], t["p2"], t["p3"]), fp
    )


def test_core_camera_imports_are_pure() -> None:
    files = [*(PKG / "core" / "camera").glob("*.py"), PKG / "core" / "calibration.py"]
    bad = {"occfuse.io", "click", "yaml", "mcap", "rich", "occfuse.sim", "occfuse.cli"}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            for n in names:
                assert not any(n == b or n.startswith(b + ".") for b in bad), (f, n)


# ---- eq. 1-7 -----------------------------------------------------------------------------------


def test_distortion_matches_the_simulator_and_inverts() -> None:
    geom, model = truth_geometry(), CameraModel(SPEC)
    uv = np.array([[0.0, 0.0], [319.0, 239.0], [100.0, 50.0], [159.5, 119.5]])
    ideal = geom.distortion.corrected(uv) + geom.distortion.centre
    np.testing.assert_allclose(ideal, model.undistort_points(uv), atol=1e-9)
    np.testing.assert_allclose(geom.distortion.distort(ideal), uv, atol=1e-6)
    # barrel (p1 > 0): the corner's ideal radius is larger than its observed one
    assert np.hypot(*(ideal[0] - (159.5, 119.5))) > np.hypot(159.5, 119.5)


def test_horizon_row_is_masked() -> None:
    fp = FloorParams(0.0, -150.0, -0.866, -260.0, 0.0, -0.333, 0.0)  # v axis down
    _x0, y0, ok = image_to_paper(np.zeros(3), np.array([-150.0, -151.0, -149.0]), fp)
    assert ok.tolist() == [False, False, True]  # at and above the horizon: not floor
    assert np.isnan(y0[:2]).all()
    assert y0[2] == pytest.approx(260.0 - 0.333)  # one row below: -Y / 1 + ycam


def test_paper_frame_maps_onto_rep103_in_one_function() -> None:
    # straight ahead in the paper (y0) is +x of base_link; paper +x0 (right) is -y
    assert np.allclose(paper_to_base(np.array(0.0), np.array(2.0), 0.0), (2.0, 0.0))
    assert np.allclose(paper_to_base(np.array(1.0), np.array(0.0), 0.0), (0.0, -1.0))
    # eq. 6-7 literal with the paper's heading ωrob = yaw - π/2
    x0, y0, a, pose = 0.3, 1.7, 0.2, (1.0, -2.0, 0.7)
    om = pose[2] - math.pi / 2
    lit = (
        pose[0] + x0 * math.cos(a + om) - y0 * math.sin(a + om),
        pose[1] + x0 * math.sin(a + om) + y0 * math.cos(a + om),
    )
    assert np.allclose(paper_to_world(np.array(x0), np.array(y0), a, pose), lit)
    assert np.allclose(base_to_paper(*paper_to_base(np.array(x0), np.array(y0), a), a), (x0, y0))


def test_a_world_point_lands_in_its_cell() -> None:
    geom, model = truth_geometry(), CameraModel(SPEC)
    pose = (2.0, 1.0, 0.6)
    world = np.array([[3.52, 2.21, 0.0], [4.03, 2.91, 0.0], [2.94, 1.87, 0.0]])
    uv, ok = model.project(world, pose)
    assert ok.all()
    xy, valid = geom.pixel_to_base(uv)
    x, y = paper_to_world(
        *base_to_paper(xy[:, 0], xy[:, 1], geom.floor.alpha), geom.floor.alpha, pose
    )
    assert valid.all()
    np.testing.assert_allclose(np.column_stack([x, y]), world[:, :2], atol=1e-6)
    cells = np.floor(np.column_stack([x, y]) / 0.05)
    assert (cells == np.floor(world[:, :2] / 0.05)).all()


def test_floor_from_pinhole_is_the_truth() -> None:
    t = calibration_truth(SPEC)
    m = SPEC.mount
    fp = floor_from_pinhole(
        t["fx"], t["fy"], t["cx"], t["cy"], (t["uc"], t["vc"]), m.z, t["pitch"], m.x, m.y, m.yaw
    )
    for k, v in t["paper"].items():
        if k != "omega_offset":
            assert getattr(fp, k) == pytest.approx(v, abs=1e-9)


def test_mount_from_optical_frame() -> None:
    th, psi = 0.5, 0.3  # optical z = (cos th cos psi, cos th sin psi, -sin th)
    rot = np.column_stack(
        [
            [math.sin(psi), -math.cos(psi), 0.0],
            [-math.sin(th) * math.cos(psi), -math.sin(th) * math.sin(psi), -math.cos(th)],
            [math.cos(th) * math.cos(psi), math.cos(th) * math.sin(psi), -math.sin(th)],
        ]
    )
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(rot).as_quat()
    assert mount_from_optical(tuple(q)) == pytest.approx((th, psi))


def test_lookup_covers_the_view_once() -> None:
    lk = build_floor_lookup(truth_geometry(), 0.05, 4.0)
    assert lk.row0 >= 0 and lk.in_view.sum() > 1000
    rows = np.asarray(lk.matrix.sum(axis=1)).ravel()
    np.testing.assert_allclose(rows[lk.in_view.ravel()], 1.0, atol=1e-5)  # averages
    assert (lk.beam_cells >= 0).any(axis=1).all()
    bins = np.asarray(lk.beam_matrix.sum(axis=1)).ravel()
    np.testing.assert_allclose(bins[lk.beam_valid.ravel()], 1.0, atol=1e-5)
    assert lk.beam_valid.any(axis=1).mean() > 0.95  # (a beam at the view's edge may miss it)


# ---- eq. 11-13 ----------------------------------------------------------------------------------


def test_bin_index_at_the_ends() -> None:
    assert bin_index(0.0) == 0 and bin_index(1.0) == 19  # printed ceil(20h) would give 0 and 20
    assert bin_index(0.05) == 1 and bin_index(0.0499) == 0 and bin_index(0.999) == 19
    assert flat_bins(np.array([[[255, 255, 255]]], np.uint8))[0, 0] == 19 * 400 + 19 * 20 + 19


def test_unseen_colours_are_obstacles() -> None:
    prof = HistogramProfile()
    assert (prof.table() == 1.0).all()
    hsv8 = np.array([[10, 200, 100], [10, 200, 100], [10, 200, 100], [200, 50, 50]], np.uint8)
    h = accumulate(hsv8, np.array([0, 0, 1, 2]))
    t = h.table()
    b = (bin_index(10 / 256), bin_index(200 / 255), bin_index(100 / 255))
    assert t[b] == pytest.approx(1 / 3)  # o / (f + o) = 1 / 3
    assert h.empty_bins() == 20**3 - 1  # the ignored label (2) counts nowhere
    assert h.p_occ(np.array([0.5, 0.5, 0.5])) == 1.0


def test_gaussian_hue_wraps_around() -> None:
    g = GaussianProfile(0.98, 0.5, 0.5, 0.1)
    assert hue_difference(0.02, 0.98) == pytest.approx(0.04)
    assert g.p_occ(np.array([0.02, 0.5, 0.5])) == pytest.approx(g.p_occ(np.array([0.94, 0.5, 0.5])))
    assert g.p_occ(np.array([0.98, 0.5, 0.5])) == pytest.approx(0.0)  # the floor colour is free
    assert g.p_occ(np.array([0.02, 0.5, 0.5])) == pytest.approx(1 - math.exp(-0.0016 / 0.02))


def test_occupancy_image_uses_the_bins() -> None:
    f = np.zeros((20, 20, 20), np.int64)
    o = np.zeros_like(f)
    f[0, 0, 19] = 3  # white: h 0, s 0, v 1
    o[0, 0, 19] = 1
    img = np.full((2, 2, 3), 255, np.uint8)
    out = occupancy_image(img, compile_profile(HistogramProfile(f, o)))
    np.testing.assert_allclose(out, 0.25)
    img[0, 0] = (0, 0, 255)  # red: never seen
    assert occupancy_image(img, compile_profile(HistogramProfile(f, o)))[0, 0] == 1.0


# ---- eq. 14-17 ----------------------------------------------------------------------------------


def test_bayes_accumulation_by_hand() -> None:
    p = np.array([[0.1, 0.9, 0.1]])
    ok = np.ones_like(p, bool)
    got = post_process(p, ok, VisibilityParams("bayes", clamp=0.02))
    a1 = min(0.9 * 0.98 / (0.9 * 0.98 + 0.1 * 0.02), 0.98)  # clamped: 0.98
    a2 = 0.1 * a1 / (0.1 * a1 + 0.9 * (1 - a1))
    np.testing.assert_allclose(got, [[0.9 * 0.98, 0.1 * a1, 0.9 * a2]])
    prod = post_process(p, ok, VisibilityParams("product"))
    np.testing.assert_allclose(prod, [[0.9, 0.1 * 0.9, 0.9 * 0.09]])


def test_border_needs_three_succeeding_cells() -> None:
    assert first_run(np.array([[0, 1, 1, 0, 1, 1, 1, 0]], bool), 3).tolist() == [4]
    p = np.array(
        [
            [0.05, 0.95, 0.05, 0.05, 0.9, 0.9, 0.9, 0.9],  # one occluding cell: ignored
            [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05],
        ]
    )
    ok = np.ones_like(p, bool)
    dist = 0.05 * np.arange(8) + 0.5
    beams, _ = beam_ranges(p, ok, dist)
    assert beams.hit.tolist() == [True, False]
    assert beams.range[0] == pytest.approx(dist[4])
    assert beams.range[1] == pytest.approx(dist[7])  # no border: the end of the view


def test_range_model_eq17() -> None:
    m = CameraRangeModel(xi=(0.1, 0.0, 0.0), p_occ=0.8, p_free_min=0.1)
    s = np.arange(0.0, 3.0, 0.025)[None, :]
    lo = beam_logodds(s, np.array([0.5]), np.array([2.0]), np.array([True]), m, 0.05)[0]
    i = int(np.argmin(np.abs(s[0] - 0.95)))  # d = (r - ξ) / 2 -> p = 1/4
    assert lo[i] == pytest.approx(logit(0.25))
    assert np.isnan(lo[s[0] < 0.5]).all() and np.isnan(lo[s[0] > 2.1 + 1e-9]).all()
    band = lo[(s[0] >= 1.9) & (s[0] <= 2.1)]
    assert band.max() == pytest.approx(logit(0.8) * 0.05 / 0.1, rel=1e-6)
    assert band.sum() * 0.025 / 0.05 == pytest.approx(logit(0.8), rel=0.1)  # one hit's evidence


def test_xi_is_quadratic_in_distance() -> None:
    fp = truth_geometry().floor
    xi = fit_xi(fp, 0.1 - 0.75 * math.tan(math.radians(30)) * 0, 5.0)
    d = np.linspace(0.5, 5.0, 10)
    exact = xi_exact(d + 0.1, fp)
    approx = xi[0] + xi[1] * d + xi[2] * d * d
    assert np.abs(exact - approx).max() < 0.01
    assert exact[-1] > 4 * exact[3]  # grows about as d²


def test_the_band_does_not_spread_a_cell_in_front_of_the_border() -> None:
    """Near the camera ξ(r) is below a cell: the band's cell-size floor widens it behind the
    border only, so the floor cell in front of a face gets no occupied evidence."""
    m = CameraRangeModel(xi=(0.01, 0.0, 0.0), p_occ=0.8, p_free_min=0.3)
    s = np.arange(0.0, 3.0, 0.05)[None, :]
    lo = beam_logodds(s, np.array([0.3]), np.array([2.0]), np.array([True]), m, 0.1)[0]
    at = {round(float(x), 2): v for x, v in zip(s[0], lo, strict=True)}
    assert at[2.0] == pytest.approx(logit(0.8))  # the peak, at r
    assert at[2.05] == pytest.approx(0.5 * logit(0.8))  # behind: a cell wide
    assert at[1.95] == pytest.approx(0.0, abs=1e-9)  # half a cell in front: nothing (was half)
    assert np.nan_to_num(lo[s[0] < 1.95]).max() <= 0.0
    # where ξ(r) is wider than half a cell the paper's symmetric band stands
    wide = CameraRangeModel(xi=(0.1, 0.0, 0.0), p_occ=0.8, p_free_min=0.3)
    lo = beam_logodds(s, np.array([0.3]), np.array([2.0]), np.array([True]), wide, 0.05)[0]
    i = int(np.argmin(np.abs(s[0] - 1.95)))
    assert lo[i] == pytest.approx(0.5 * logit(0.8) * 0.05 / 0.1)


def test_a_face_on_a_cell_border_marks_no_floor_cell_in_front() -> None:
    """A fan of beams to a wall whose face is at x = 2.0 m (a cell border), each border found
    5-10 cm behind the face (the bird's-eye cell there holds the face in its near half): the
    cells in front of the wall get free evidence only, the cell at it the hit."""
    spec = GridSpec((-0.5, -1.0), 0.1, (20, 40))
    grid = LogOddsMap(spec)
    angles = np.linspace(-0.2, 0.2, 41)
    ranges = (2.05 + np.linspace(0.001, 0.049, 41)) / np.cos(angles)
    model = CameraRangeModel(xi=(0.01, 0.0, 0.0))
    integrate_beams(grid, (0.0, 0.0), angles, np.full(41, 0.3), ranges, np.ones(41, bool), model)
    x = spec.origin_m[0] + (np.arange(40) + 0.5) * 0.1
    for row in grid.logodds[9:11]:  # y = -0.05, 0.05
        assert (row[(x > 0.35) & (x < 2.0)] < 0).all()
        assert row[np.argmin(np.abs(x - 2.05))] > 0


@pytest.mark.parametrize("face_deg", [0, 20, 35, 45, 60])
def test_a_beam_finds_a_face_where_it_is_at_any_angle(face_deg: int) -> None:
    """A red face on a grey floor, 1.8 m ahead, turned ``face_deg`` from square to the camera:
    every beam's border lies at the face or at most a bin beyond it (a bin's centre), never
    before it. Beams that read the square bird's-eye cells found it up to 0.9 cell before an
    oblique face (the cell held floor beside the beam), and the band marked the floor there."""
    from occfuse.core.sensors.camera.pipeline import make_pipeline

    geom, res = truth_geometry(), 0.1
    pipe = make_pipeline(geom, GaussianProfile(0.0, 0.0, 0.5, 0.1), res, 4.0)
    lk = pipe.lookup
    n = np.array([math.cos(math.radians(face_deg)), math.sin(math.radians(face_deg))])
    c = float(n @ np.array(lk.foot)) + 1.8
    uu, vv = np.meshgrid(np.arange(geom.width, dtype=float), np.arange(geom.height, dtype=float))
    xy, ok = geom.pixel_to_base(np.column_stack([uu.ravel(), vv.ravel()]))
    beyond = ~ok | (xy @ n > c)  # the face's pixels project onto the floor beyond its base
    bgr = np.where(beyond[:, None], [0, 0, 200], [128, 128, 128]).astype(np.uint8)
    beams = pipe.frame(bgr.reshape(geom.height, geom.width, 3)).beams
    along = np.column_stack([np.cos(lk.beam_angles), np.sin(lk.beam_angles)]) @ n
    face = (c - n @ np.array(lk.foot)) / along  # distance from the foot to the face, per beam
    seen = beams.hit & (face < 3.5)
    assert seen.sum() > 20
    err = (beams.range - face)[seen] / res
    assert err.min() >= -0.15 and err.max() <= 1.1, (err.min(), err.max())


def test_a_frames_beams_vote_in_each_cell() -> None:
    """Nine beams 0.2 mrad apart cross the same cells; one finds a (stray) border at 2.0 m. The
    cell there is the mean of their values: free, as its neighbours saw it. With all nine
    ending there it is the hit."""
    spec = GridSpec((-0.5, -1.0), 0.1, (20, 40))
    angles = np.linspace(-0.0008, 0.0008, 9)
    model = CameraRangeModel(xi=(0.01, 0.0, 0.0))
    cell = spec.world_to_cell(np.array([2.05]), np.array([0.0]))
    one = LogOddsMap(spec)
    ranges, hit = np.full(9, 3.5), np.zeros(9, bool)
    ranges[4], hit[4] = 2.05, True
    integrate_beams(one, (0.0, 0.0), angles, np.full(9, 0.3), ranges, hit, model)
    assert one.logodds[cell[0][0], cell[1][0]] < 0
    every = LogOddsMap(spec)
    integrate_beams(
        every, (0.0, 0.0), angles, np.full(9, 0.3), np.full(9, 2.05), np.ones(9, bool), model
    )
    assert every.logodds[cell[0][0], cell[1][0]] == pytest.approx(logit(0.8), rel=1e-5)
