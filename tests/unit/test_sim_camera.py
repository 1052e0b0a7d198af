"""The simulator's camera: projection, distortion (eq. 1-3), floor geometry (eq. 4-7), rendering.

The default camera is the simulator's: 320x240, fx = fy = 260, 0.75 m high, pitched 30 deg down.
In the paper's undistorting eq. 1-3, ``p1 > 0`` is barrel distortion (see the first tests).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import yaml

import occfuse.sim.camera.render as camera_module
from occfuse.sim.camera.model import CameraModel
from occfuse.sim.camera.pattern import calibration_truth, render_calibration_pattern
from occfuse.sim.camera.render import CEILING_BGR, make_floor_texture
from occfuse.sim.world import (
    CameraSpec,
    Colour,
    Distortion,
    Faces,
    Floor,
    Mount,
    Obstacle,
    Robot,
    Wall,
    World,
    faces,
)

BARREL = Distortion(p1=3e-7)
PINCUSHION = Distortion(p1=-3e-7)
ODD = Distortion(uc=165.0, vc=112.0, p1=4e-7, p2=-2e-12, p3=1e-17)  # decentred, three terms


def eq_1_3(uv: np.ndarray, uc: float, vc: float, p: tuple[float, float, float]) -> np.ndarray:
    """The paper's eq. 1-3, written out independently: observed -> ideal pixels."""
    rel = np.asarray(uv, float) - [uc, vc]
    d = np.sum(rel**2, axis=1, keepdims=True)
    return [uc, vc] + rel * (1 + p[0] * d + p[1] * d**2 + p[2] * d**3)


def world_faces(*obstacles: Obstacle, walls: tuple[Wall, ...] = ()) -> Faces:
    return faces(World(robot=Robot(start=(0.0, 0.0, 0.0)), walls=walls, obstacles=obstacles))


def plain_floor(rgb: tuple[float, float, float], bounds=(-2.0, -6.0, 12.0, 6.0)):
    floor = Floor(colour=Colour(rgb=rgb), texture=0.0, shadows=False)
    return make_floor_texture(floor, bounds, np.random.default_rng(0))


def ideal_pixels(cam: CameraModel, pts: np.ndarray, pose) -> np.ndarray:
    """K [R|t] of world points, the plain pinhole."""
    rot, t = cam.camera_pose(pose)
    p = cam.k @ np.hstack([rot.T, (-rot.T @ t)[:, None]])
    h = np.hstack([pts, np.ones((len(pts), 1))]) @ p.T
    return h[:, :2] / h[:, 2:]


# ---- geometry and distortion ---------------------------------------------------------------


def test_camera_pose_looks_forward_and_down_by_the_pitch() -> None:
    cam = CameraModel(CameraSpec(mount=Mount(0.1, 0.2, 0.75, 0.3)))
    rot, t = cam.camera_pose((1.0, 2.0, math.pi / 2))
    assert np.allclose(rot.T @ rot, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(t, [1.0 - 0.2, 2.0 + 0.1, 0.75])
    view, down, right = rot[:, 2], rot[:, 1], rot[:, 0]
    psi = math.pi / 2 + 0.3
    c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    assert np.allclose(view, [c30 * math.cos(psi), c30 * math.sin(psi), -s30])
    assert np.isclose(right[2], 0.0) and down[2] < 0


def test_project_without_distortion_is_the_pinhole() -> None:
    cam = CameraModel(CameraSpec(cx=150.0, cy=130.0, fy=250.0))
    rng = np.random.default_rng(1)
    pose = (0.5, -1.0, 0.4)
    fwd, left = rng.uniform(-2, 6, 500), rng.uniform(-3, 3, 500)
    c, s = math.cos(0.4), math.sin(0.4)
    pts = np.column_stack(
        [0.5 + c * fwd - s * left, -1.0 + s * fwd + c * left, rng.uniform(0, 2, 500)]
    )
    uv, valid = cam.project(pts, pose)
    rot, t = cam.camera_pose(pose)
    front = (pts - t) @ rot[:, 2] > 0
    assert np.allclose(uv[front], ideal_pixels(cam, pts[front], pose), rtol=0, atol=1e-9)
    assert np.all(np.isnan(uv[~front])) and not valid[~front].any()
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= 319.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= 239.5)
    assert np.array_equal(valid, front & inside) and 50 < valid.sum() < 450


@pytest.mark.parametrize("dist", [BARREL, PINCUSHION, ODD, Distortion(p1=2e-6)])
def test_project_inverts_eq_1_to_3(dist: Distortion) -> None:
    cam = CameraModel(CameraSpec(distortion=dist))
    rng = np.random.default_rng(2)
    pose = (0.0, 0.0, 0.0)
    pts = np.column_stack([rng.uniform(0.8, 6, 2000), rng.uniform(-3, 3, 2000), np.zeros(2000)])
    uv, valid = cam.project(pts, pose)
    assert valid.sum() > 500
    uc = 159.5 if dist.uc is None else dist.uc
    vc = 119.5 if dist.vc is None else dist.vc
    back = eq_1_3(uv[valid], uc, vc, (dist.p1, dist.p2, dist.p3))
    assert np.abs(back - ideal_pixels(cam, pts[valid], pose)).max() < 1e-6


def test_positive_p1_is_barrel_distortion() -> None:
    # barrel: the image is compressed towards its edges, so a corner pixel shows an ideal pixel
    # farther out and the ideal canvas is larger than the image; pincushion the other way round
    barrel, pincushion = (
        CameraModel(CameraSpec(distortion=BARREL)),
        CameraModel(CameraSpec(distortion=PINCUSHION)),
    )
    corner = np.array([[0.0, 0.0]])
    centre = np.array([159.5, 119.5])
    radius = np.hypot(159.5, 119.5)
    assert np.linalg.norm(barrel.undistort_points(corner) - centre) > radius
    assert np.linalg.norm(pincushion.undistort_points(corner) - centre) < radius
    assert barrel.origin[0] < -2 < pincushion.origin[0]  # the canvas has a 2 px margin
    # and a straight ideal line bows outwards in the observed image (the middle of a vertical
    # line near the left edge lies farther left than the straight chord through its ends)
    ideal = np.column_stack([np.full(3, 20.0), [0.0, 119.5, 239.0]])
    obs = barrel.distort_points(ideal)
    assert obs[1, 0] < 0.5 * (obs[0, 0] + obs[2, 0]) - 0.3


def test_distortion_that_folds_over_inside_the_image_is_rejected() -> None:
    with pytest.raises(ValueError, match="folds over"):
        CameraModel(CameraSpec(distortion=Distortion(p1=-1e-5)))
    CameraModel(CameraSpec(distortion=Distortion(p1=-6e-6)))  # monotone to the corners: fine


# ---- rendering -----------------------------------------------------------------------------


def _crossings(gray: np.ndarray, thr: float, from_top: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per column, the sub-pixel row where the image first turns dark (from the top or bottom)."""
    g = gray.astype(float) if from_top else gray[::-1].astype(float)
    dark = g < thr
    first = dark.argmax(0)
    cols = np.flatnonzero(dark.any(0) & (first > 0))
    i = first[cols]
    light, darker = g[i - 1, cols], g[i, cols]
    pos = i - 1 + (light - thr) / (light - darker)
    return cols, pos if from_top else gray.shape[0] - 1 - pos


def _corner(cols: np.ndarray, rows: np.ndarray, apex: int) -> np.ndarray:
    """Where the curves fitted to an outline left and right of its apex column meet.

    Quadratics, so that the distortion's bending of the edges does not move the corner.
    """
    fits = [
        np.polyfit(cols[sel], rows[sel], 2)
        for sel in (
            (cols >= apex - 25) & (cols <= apex - 2),
            (cols >= apex + 2) & (cols <= apex + 25),
        )
    ]
    roots = np.roots(fits[0] - fits[1])
    u = roots[np.argmin(np.abs(roots - apex))].real
    return np.array([u, np.polyval(fits[0], u)])


@pytest.mark.parametrize("p1", [2e-6, -2e-6])
def test_rendered_box_corners_are_where_project_puts_them(p1: float) -> None:
    # a dark box turned 45 deg on a light floor, up in the image's left where distortion is large
    cam = CameraModel(CameraSpec(distortion=Distortion(p1=p1)))
    x, y, r, h = 1.5, 0.62, 0.3, 0.4
    box = Obstacle(
        polygon=((x - r, y), (x, y - r), (x + r, y), (x, y + r)),
        height=h,
        colour=Colour(rgb=(40.0, 40.0, 40.0)),
    )
    f = world_faces(box)
    img = cam.render((0.0, 0.0, 0.0), f, f.present(0.0), plain_floor((200.0, 200.0, 200.0)))
    gray = img.mean(axis=2)
    near, far = np.array([[x - r, y, 0.0]]), np.array([[x + r, y, h]])
    for corner, from_top in ((near, False), (far, True)):
        cols, rows = _crossings(gray, 115.0, from_top)
        apex = cols[np.argmax(rows)] if not from_top else cols[np.argmin(rows)]
        seen = _corner(cols, rows, int(apex))
        uv, valid = cam.project(corner, (0.0, 0.0, 0.0))
        assert valid[0]
        assert np.linalg.norm(seen - uv[0]) < 1.0, (seen, uv[0])
        # the test can tell: ignoring the distortion would be off by more than 2 px
        assert np.linalg.norm(seen - ideal_pixels(cam, corner, (0.0, 0.0, 0.0))[0]) > 2.0
    # and the whole lower outline (both bottom edges) follows the projected edges within 0.5 px
    cols, rows = _crossings(gray, 115.0, from_top=False)
    s = np.linspace(0.0, 1.0, 400)[:, None]
    edges = [near + s * (np.array([[x, y + dy, 0.0]]) - near) for dy in (-r, r)]
    uv = np.vstack([cam.project(e, (0.0, 0.0, 0.0))[0] for e in edges])
    uv = uv[np.argsort(uv[:, 0])]
    inner = (cols > uv[:, 0].min() + 2) & (cols < uv[:, 0].max() - 2)
    assert np.abs(rows[inner] - np.interp(cols[inner], uv[:, 0], uv[:, 1])).max() < 0.5


def test_a_long_wall_does_not_cover_a_box_in_front_of_it(monkeypatch) -> None:
    # the wall runs along the view; its middle is nearer than the box, its far part behind it
    wall = Wall(points=((-10.0, 0.8), (8.0, 0.8)), colour=Colour(rgb=(200.0, 30.0, 30.0)))
    box = Obstacle(
        polygon=((2.5, 0.35), (2.9, 0.35), (2.9, 0.65), (2.5, 0.65)),
        height=0.5,
        colour=Colour(rgb=(30.0, 200.0, 30.0)),
    )
    f = world_faces(box, walls=(wall,))
    tex = plain_floor((120.0, 120.0, 120.0))
    point = np.array([[2.5, 0.5, 0.45]])  # on the box's front; the wall is behind it

    def seen(piece_m: float) -> np.ndarray:
        monkeypatch.setattr(camera_module, "PIECE_M", piece_m)
        cam = CameraModel(CameraSpec())
        img = cam.render((0.0, 0.0, 0.0), f, f.present(0.0), tex)
        uv, valid = cam.project(point, (0.0, 0.0, 0.0))
        assert valid[0]
        u, v = np.round(uv[0]).astype(int)
        return img[v, u].astype(int)

    b, g, r = seen(0.5)
    assert g > 100 and r < 80 and b < 80  # the box
    b, g, r = seen(100.0)  # whole faces, sorted by their middles: the wall wrongly in front
    assert r > 100 and g < 80


def test_a_wall_split_into_pieces_shows_no_seams() -> None:
    cam = CameraModel(CameraSpec())
    wall = Wall(points=((3.0, -5.0), (3.0, 5.0)), colour=Colour(rgb=(200.0, 30.0, 30.0)))
    f = world_faces(walls=(wall,))
    img = cam.render((0.0, 0.0, 0.0), f, f.present(0.0), plain_floor((120.0, 120.0, 120.0)))
    bottom = cam.project(
        np.column_stack([np.full(200, 3.0), np.linspace(-5, 5, 200), np.zeros(200)]),
        (0.0, 0.0, 0.0),
    )[0]
    v_bottom = np.interp(np.arange(320), bottom[::-1, 0], bottom[::-1, 1])
    rows = np.arange(240)[:, None]
    wall_px = img[rows < v_bottom[None, :] - 1.0]
    assert len(wall_px) > 5000
    assert (wall_px == wall_px[0]).all()  # one face, one colour: no floor showing through
    floor_px = img[rows > v_bottom[None, :] + 1.0]
    assert (floor_px == 120).all()


@pytest.mark.parametrize("dist", [Distortion(), BARREL])
def test_no_floor_above_the_horizon(dist: Distortion) -> None:
    cam = CameraModel(CameraSpec(pitch_deg=10.0, distortion=dist))
    empty = Faces(
        np.zeros((0, 4)),
        np.zeros(0),
        np.zeros((0, 3)),
        np.zeros(0, int),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0, int),
    )
    img = cam.render((0.0, 0.0, 0.0), empty, np.zeros(0, bool), plain_floor((60.0, 60.0, 60.0)))
    v_h = 119.5 - 260.0 * math.tan(math.radians(10.0))
    # the horizon in the observed image: floor points 1e7 m away across the view
    a = np.linspace(-0.8, 0.8, 400)
    far = np.column_stack([0.1 + 1e7 * np.cos(a), 1e7 * np.sin(a), np.zeros_like(a)])
    uv = cam.project(far, (0.0, 0.0, 0.0))[0]
    horizon = np.interp(np.arange(320), uv[::-1, 0], uv[::-1, 1])
    rows = np.arange(240)[:, None]
    assert (img[rows < horizon - 1.0] == np.round(CEILING_BGR)).all()
    assert (img[rows > horizon + 1.0] == 60).all()
    if not any((dist.p1, dist.p2, dist.p3)):
        assert np.allclose(horizon, v_h, atol=1e-3)
        assert (img[: math.floor(v_h) + 1] == np.round(CEILING_BGR)).all()
        assert (img[math.floor(v_h) + 1 :] == 60).all()
        # a floor point 1000 m ahead lies just below the horizon row
        v = cam.project(np.array([[1000.0, 0.0, 0.0]]), (0.0, 0.0, 0.0))[0][0, 1]
        assert 0.0 < v - v_h < 0.5


def test_same_seed_same_image_and_exposure_gain() -> None:
    world = World(
        robot=Robot(start=(0.0, 0.0, 0.0)),
        walls=(Wall(points=((4.0, -3.0), (4.0, 3.0))),),
        obstacles=(Obstacle(polygon=((2.0, -0.3), (2.4, -0.3), (2.4, 0.1), (2.0, 0.1))),),
        floor=Floor(colour=Colour(rgb=(95.0, 108.0, 135.0)), texture=10.0),
    )
    f = faces(world)
    cam = CameraModel(CameraSpec(distortion=BARREL))
    tex = make_floor_texture(world.floor, (-1.0, -4.0, 5.0, 4.0), np.random.default_rng(3), f)
    tex2 = make_floor_texture(world.floor, (-1.0, -4.0, 5.0, 4.0), np.random.default_rng(3), f)
    assert np.array_equal(tex.image, tex2.image)

    def shot(gain: float, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        return cam.render((0.0, 0.0, 0.0), f, f.present(0.0), tex, gain, rng)

    a, b, c = shot(1.0, 5), shot(1.0, 5), shot(1.0, 6)
    assert a.shape == (240, 320, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    noise = a.astype(float) - cam.render((0.0, 0.0, 0.0), f, f.present(0.0), tex)
    assert 1.5 < noise.std() < 2.5 and abs(noise.mean()) < 0.1  # SENSOR_NOISE_STD = 2
    bright, dark = shot(3.0, 5), shot(0.2, 5)
    assert (bright.max(axis=2) == 255).mean() > 0.9 and (bright == 255).mean() > 0.6
    assert dark.mean() < 0.3 * a.mean() and dark.max() < 80


def test_floor_texture_affine_gradient_and_shadows() -> None:
    floor = Floor(
        colour=Colour(rgb=(100.0, 100.0, 100.0)),
        texture=0.0,
        texture_scale=0.01,
        gradient=(0.1, 0.0),
        shadows=True,
    )
    box = Obstacle(polygon=((1.0, 1.0), (1.5, 1.0), (1.5, 1.5), (1.0, 1.5)))
    tex = make_floor_texture(
        floor, (0.0, 0.0, 4.0, 2.0), np.random.default_rng(0), world_faces(box)
    )
    assert tex.image.shape == (200, 400, 3)

    def at(x: float, y: float) -> float:
        col, row = tex.world_to_texel @ [x, y, 1.0]
        return float(tex.image[round(row), round(col), 0])

    assert np.allclose(tex.world_to_texel @ [0.005, 0.005, 1.0], [0.0, 0.0])
    assert at(3.5, 0.3) == round(100 * (1 + 0.1 * 1.5)) and at(0.5, 0.3) == round(100 * 0.85)
    assert at(1.25, 0.99) < 0.75 * 100 * (1 + 0.1 * -0.75)  # in the shadow next to the box
    assert at(1.25, 0.8) == round(100 * (1 + 0.1 * -0.75))  # 0.2 m away: none


# ---- calibration ----------------------------------------------------------------------------


def _line_points(gray: np.ndarray) -> np.ndarray:
    """(column, row) centroids of the thin dark runs along each row: points on vertical lines."""
    pts = []
    for v in range(gray.shape[0]):
        row = 255.0 - gray[v].astype(float)
        edges = np.flatnonzero(np.diff(np.r_[0, (row > 100).astype(int), 0])).reshape(-1, 2)
        for j0, j1 in edges:
            if j1 - j0 <= 6 and j0 >= 3 and j1 <= len(row) - 3:
                js = np.arange(j0 - 2, j1 + 2)
                pts.append((np.sum(js * row[js]) / row[js].sum(), v))
    return np.array(pts)


def _worst_rms(pts: np.ndarray, label: np.ndarray) -> float:
    """Largest RMS distance of the points of one line (same label) to their fitted line."""
    rms = []
    for k in np.unique(label):
        p = pts[label == k]
        if len(p) >= 30:
            rms.append(np.linalg.svd(p - p.mean(0), compute_uv=False)[-1] / math.sqrt(len(p)))
    assert len(rms) >= 10
    return max(rms)


@pytest.mark.parametrize("dist", [BARREL, PINCUSHION, ODD])
def test_calibration_pattern_lines_are_straight_after_eq_1_to_3(dist: Distortion) -> None:
    spec = CameraSpec(distortion=dist)
    img = render_calibration_pattern(spec, spacing_px=20)
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    cam = CameraModel(spec)
    for axis in (0, 1):  # vertical lines (found along rows), then horizontal ones
        gray = img[..., 0] if axis == 0 else img[..., 0].T
        pts = _line_points(gray)
        pts = pts if axis == 0 else pts[:, ::-1]
        ideal = eq_1_3(pts, cam.uc, cam.vc, (dist.p1, dist.p2, dist.p3))
        across, along = (0, 1) if axis == 0 else (1, 0)
        centre = np.array([cam.cx, cam.cy])
        label = np.round((ideal[:, across] - centre[across]) / 20)
        off = (ideal[:, along] - centre[along]) / 20
        clear = np.abs(off - np.round(off)) * 20 > 4  # away from the crossing lines
        straight = _worst_rms(ideal[clear], label[clear])
        bent = _worst_rms(pts[clear], label[clear])
        assert straight < 0.3 and straight < 0.05
        assert bent > 0.1 and bent > 5 * straight


def test_paper_floor_parameters_are_exact() -> None:
    # a camera off the robot's axis, yawed, with its principal point and distortion centre
    # off the image centre: eq. 4-7 with the derived parameters give the true floor points
    spec = CameraSpec(
        cx=150.0,
        cy=126.0,
        fy=250.0,
        mount=Mount(0.15, 0.08, 0.7, 0.25),
        pitch_deg=25.0,
        distortion=Distortion(uc=162.0, vc=117.0),
    )
    cam = CameraModel(spec)
    p = calibration_truth(spec)["paper"]
    pose = (1.3, -0.4, 0.7)
    rng = np.random.default_rng(4)
    fwd, left = rng.uniform(0.5, 8.0, 3000), rng.uniform(-4.0, 4.0, 3000)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    pts = np.column_stack(
        [pose[0] + c * fwd - s * left, pose[1] + s * fwd + c * left, np.zeros(3000)]
    )
    for dist, tol in ((spec.distortion, 1e-9), (Distortion(uc=162.0, vc=117.0, p1=3e-7), 1e-6)):
        cam = CameraModel(
            CameraSpec(
                cx=150.0, cy=126.0, fy=250.0, mount=spec.mount, pitch_deg=25.0, distortion=dist
            )
        )
        uv, valid = cam.project(pts, pose)
        assert valid.sum() > 300
        ideal = eq_1_3(uv[valid], 162.0, 117.0, (dist.p1, dist.p2, dist.p3))
        u1, v1 = ideal[:, 0] - 162.0, ideal[:, 1] - 117.0  # eq. 2-3: u', v'
        den = v1 - p["delta_v"]
        assert (den > 0).all()  # v axis down: the floor is below the horizon, v' - dv > 0
        for sign in (1.0, -1.0):  # (v', dv, X, Y) -> -(v', dv, X, Y), the upward-v form
            x0 = -(u1 - p["delta_u"]) * sign * p["X"] / (sign * den) + p["xcam"]  # eq. 4
            y0 = -sign * p["Y"] / (sign * den) + p["ycam"]  # eq. 5
            a = p["alpha"] + pose[2] + p["omega_offset"]
            x = pose[0] + x0 * math.cos(a) - y0 * math.sin(a)  # eq. 6
            y = pose[1] + x0 * math.sin(a) + y0 * math.cos(a)  # eq. 7
            err = np.hypot(x - pts[valid, 0], y - pts[valid, 1])
            assert err.max() < tol, err.max()
    h, th = 0.7, math.radians(25.0)
    assert math.isclose(p["Y"], -h * 250.0 / math.cos(th) ** 2)
    assert math.isclose(p["X"], -h * 250.0 / (260.0 * math.cos(th)))
    assert math.isclose(p["delta_v"], 126.0 - 117.0 - 250.0 * math.tan(th))
    assert math.isclose(p["delta_u"], 150.0 - 162.0) and p["alpha"] == 0.25


@pytest.mark.parametrize(
    ("dist", "tol"),
    [(BARREL, 1e-3), (PINCUSHION, 1e-3), (Distortion(p1=1e-6, p2=-5e-12), 0.01), (ODD, 0.3)],
)
def test_plumb_bob_fit_reproduces_eq_1_to_3(dist: Distortion, tol: float) -> None:
    cam = CameraModel(CameraSpec(distortion=dist))
    info = cam.camera_info(123)
    assert info.distortion_model == "plumb_bob" and info.d.shape == (5,)
    assert info.d[2] == 0.0 and info.d[3] == 0.0 and info.stamp_ns == 123
    assert np.array_equal(info.k, cam.k) and info.p is not None and info.p.shape == (3, 4)
    obs = np.stack(np.meshgrid(np.arange(320.0), np.arange(240.0)), -1).reshape(-1, 2)
    und = cv2.undistortPoints(obs.reshape(-1, 1, 2), info.k, info.d, P=info.k).reshape(-1, 2)
    ideal = eq_1_3(obs, cam.uc, cam.vc, (dist.p1, dist.p2, dist.p3))
    residual = np.abs(und - ideal).max()
    print(f"plumb_bob {dist}: D = {info.d}, max residual {residual:.2e} px")
    assert residual < tol


def test_zero_distortion_has_zero_plumb_bob_and_no_remap() -> None:
    cam = CameraModel(CameraSpec())
    assert np.array_equal(cam.camera_info(0).d, np.zeros(5))
    assert cam.canvas_size == (320, 240) and cam.origin == (0, 0)


def test_calibration_truth_is_plain_yaml() -> None:
    spec = CameraSpec(distortion=BARREL, mount=Mount(0.1, 0.0, 0.75, 0.0))
    truth = calibration_truth(spec)
    back = yaml.safe_load(yaml.safe_dump({"camera": truth}))["camera"]
    assert back == truth
    assert truth["p1"] == 3e-7 and truth["uc"] == 159.5 and truth["vc"] == 119.5
    assert truth["pitch_deg"] == 30.0 and truth["mount"] == {
        "x": 0.1,
        "y": 0.0,
        "z": 0.75,
        "yaw": 0.0,
    }
    t30 = math.tan(math.radians(30.0))
    assert math.isclose(truth["paper"]["ycam"], 0.1 - 0.75 * t30)
    assert math.isclose(truth["paper"]["delta_v"], -260.0 * t30)
    assert len(truth["plumb_bob"]) == 5
