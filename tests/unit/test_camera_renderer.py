"""Simulated camera images agree with the camera model; options and determinism."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from match_runtime.field import FIELD
from match_runtime.messages import Pose2D, SceneRobot, SceneSnapshot, Vec3
from robot_agent.framework import ParameterError, load_parameters
from robot_agent.hardware.camera import (
    CameraImageParameters,
    CameraRenderer,
    CameraScene,
    RobotInScene,
    bench_render,
    random_scene,
    scene_from_snapshot,
)
from robot_agent.hardware.camera.field_texture import carpet_half_extent_mm, line_mask
from robot_agent.hardware.camera.renderer import (
    BALL_BLACK_BGR,
    CARPET_BGR,
    CEILING_BGR,
    FLOOR_BGR,
    LINE_BGR,
    motion_blur_kernel,
    yuv422_to_bgr,
)
from robot_agent.hardware.camera.scene import JERSEY_BGR, TeamColour

RENDERER = CameraRenderer()
MARK = FIELD.penalty_mark(1)
BLUE = JERSEY_BGR[TeamColour.BLUE]
RED = JERSEY_BGR[TeamColour.RED]


def _blob(mask: np.ndarray, pixel: np.ndarray) -> np.ndarray:
    """Pixel coordinates (u, v) of the connected component of ``mask`` at ``pixel``."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    label = labels[int(round(pixel[1])), int(round(pixel[0]))]
    assert label != 0, "nothing rendered at the predicted pixel"
    v, u = np.nonzero(labels == label)
    return np.column_stack([u, v]).astype(float)


def _image_centroid_of_ground_shape(model, points_field: np.ndarray) -> np.ndarray:
    """Area centroid in the image of a ground shape sampled uniformly on the ground."""
    homography = model.ground_to_image_homography()
    projected = np.column_stack([points_field[:, :2], np.ones(len(points_field))]) @ homography.T
    weight = np.abs(np.linalg.det(homography) / projected[:, 2] ** 3)  # image area per ground area
    pixels = projected[:, :2] / projected[:, 2:]
    return (pixels * weight[:, None]).sum(axis=0) / weight.sum()


def _penalty_mark_samples() -> np.ndarray:
    grid = np.linspace(-50.0, 50.0, 401)
    x, y = np.meshgrid(grid, grid)
    arm = FIELD.line_width_mm / 2.0
    inside = ((np.abs(x) <= 50.0) & (np.abs(y) <= arm)) | ((np.abs(x) <= arm) & (np.abs(y) <= 50.0))
    return np.column_stack([x[inside] + MARK[0], y[inside] + MARK[1], np.zeros(inside.sum())])


# --------------------------------------------------------------------------- geometry
MARK_VIEWS = [
    ("top", CameraScene(MARK[0] - 1500.0, 200.0, 0.1, head_pitch_rad=0.3)),
    ("top", CameraScene(MARK[0] - 2000.0, 600.0, -0.3, head_pitch_rad=0.35)),
    ("top", CameraScene(MARK[0] + 1200.0, -300.0, math.pi, head_yaw_rad=-0.15, head_pitch_rad=0.4,
                        body_roll_rad=0.05, body_pitch_rad=0.04)),
    ("bottom", CameraScene(MARK[0] - 650.0, -100.0, -0.2, head_yaw_rad=0.2, head_pitch_rad=0.1)),
    ("bottom", CameraScene(MARK[0], 700.0, -math.pi / 2, head_pitch_rad=-0.2,
                           torso_height_mm=290.0)),
]


@pytest.mark.parametrize("camera,scene", MARK_VIEWS)
def test_penalty_mark_renders_where_the_camera_model_projects_it(camera, scene):
    image = RENDERER.render(scene, camera)
    model = RENDERER.camera_model(scene, camera)
    centre, in_front = model.project_field_to_pixel(np.array([MARK[0], MARK[1], 0.0]))
    assert in_front and model.intrinsics.in_image(centre)
    white = image.min(axis=2) > 180
    blob = _blob(white, centre)
    assert len(blob) > 20
    rendered = blob.mean(axis=0)
    # the blob's centroid is the image-area centroid of the projected mark ...
    expected = _image_centroid_of_ground_shape(model, _penalty_mark_samples())
    assert np.linalg.norm(rendered - expected) < 0.3
    # ... and within 1 px of the projection of the mark's centre (perspective shifts it)
    assert np.linalg.norm(rendered - centre) < 1.0


BALL_VIEWS = [
    ("top", CameraScene(1000.0, 1500.0, 0.0, head_pitch_rad=0.3), (2200.0, 1300.0)),
    ("top", CameraScene(1000.0, 1500.0, 0.3, head_yaw_rad=-0.2, head_pitch_rad=0.2),
     (2600.0, 1900.0)),
    ("top", CameraScene(-3000.0, -1000.0, 2.0, head_yaw_rad=-1.6, head_pitch_rad=0.1), (0.0, 0.0)),
    ("bottom", CameraScene(1500.0, 1500.0, 0.0, head_pitch_rad=0.0), (2000.0, 1600.0)),
    ("bottom", CameraScene(1700.0, 1400.0, 1.0, head_yaw_rad=-0.7, head_pitch_rad=0.3),
     (2100.0, 1400.0)),
]


def _ray_cast_sphere(model, centre_field: np.ndarray, radius: float) -> np.ndarray:
    """Pixels (u, v) whose centre ray hits the sphere: an independent silhouette."""
    k = model.intrinsics
    v, u = np.mgrid[0:k.height_px, 0:k.width_px]
    pixels = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    rays = model.pixel_to_field_rays(pixels)
    to_centre = centre_field - model.position_field_mm
    along = rays @ to_centre
    miss_sq = to_centre @ to_centre - along ** 2
    return pixels[(along > 0) & (miss_sq <= radius * radius)]


@pytest.mark.parametrize("camera,scene,ball_xy", BALL_VIEWS)
def test_ball_renders_where_the_camera_model_projects_its_centre(camera, scene, ball_xy):
    centre_field = np.array([ball_xy[0], ball_xy[1], FIELD.ball_radius_mm])
    empty = RENDERER.render(scene, camera)
    scene = dataclasses.replace(scene, ball_field_mm=tuple(centre_field))
    image = RENDERER.render(scene, camera)
    model = RENDERER.camera_model(scene, camera)
    centre, in_front = model.project_field_to_pixel(centre_field)
    assert in_front and model.intrinsics.in_image(centre)
    blob = _blob(np.any(image != empty, axis=2), centre)
    # the same pixels as a per-pixel ray cast of the sphere ...
    cast = _ray_cast_sphere(model, centre_field, FIELD.ball_radius_mm)
    assert np.linalg.norm(blob.mean(axis=0) - cast.mean(axis=0)) < 0.3
    assert len(blob) == pytest.approx(len(cast), rel=0.1)
    # ... and within 1 px of the projection of the ball's centre
    assert np.linalg.norm(blob.mean(axis=0) - centre) < 1.0
    pixels = image[blob[:, 1].astype(int), blob[:, 0].astype(int)]
    dark = np.all(pixels <= np.array(BALL_BLACK_BGR) + 10, axis=1).mean()
    assert 0.1 < dark < 0.5  # black patches on a white ball


def test_ball_near_the_image_border_is_still_exact():
    """Off-axis and close, the silhouette's centre leaves the projected centre (perspective)."""
    scene = CameraScene(1700.0, 1400.0, 1.0, head_yaw_rad=-0.9, head_pitch_rad=0.3,
                        ball_field_mm=(2000.0, 1300.0, 50.0))
    image = RENDERER.render(scene, "bottom")
    empty = RENDERER.render(dataclasses.replace(scene, ball_field_mm=None), "bottom")
    model = RENDERER.camera_model(scene, "bottom")
    cast = _ray_cast_sphere(model, np.array(scene.ball_field_mm), FIELD.ball_radius_mm)
    blob = _blob(np.any(image != empty, axis=2), cast.mean(axis=0))
    assert np.linalg.norm(blob.mean(axis=0) - cast.mean(axis=0)) < 0.3


def _strict_and_loose_line_masks(x, y):
    thin = dataclasses.replace(FIELD, line_width_mm=30.0, penalty_mark_size_mm=80.0)
    wide = dataclasses.replace(FIELD, line_width_mm=70.0, penalty_mark_size_mm=120.0)
    return line_mask(x, y, thin), line_mask(x, y, wide)


@pytest.mark.parametrize("camera", ["top", "bottom"])
def test_ground_pixels_show_the_field_lines_of_their_ground_point(camera):
    rng = np.random.default_rng(11)
    half_x, half_y = carpet_half_extent_mm(FIELD)
    decided = 0
    for _ in range(6):
        scene = CameraScene(rng.uniform(-4000, 4000), rng.uniform(-2500, 2500),
                            rng.uniform(-math.pi, math.pi), head_yaw_rad=rng.uniform(-1, 1),
                            head_pitch_rad=rng.uniform(0.1, 0.5))
        image = RENDERER.render(scene, camera)
        model = RENDERER.camera_model(scene, camera)
        v, u = np.mgrid[0:240, 0:320]
        pixels = np.column_stack([u.ravel(), v.ravel()]).astype(float)
        ground, valid = model.back_project_pixel_to_ground(pixels)
        colours = image.reshape(-1, 3)
        inside = valid & (np.abs(ground[:, 0]) < half_x - 10) & (np.abs(ground[:, 1]) < half_y - 10)
        # goals stand on the ground and hide what lies behind them: stay in front of them
        in_front_of_goals = np.abs(ground[:, 0]) < FIELD.half_length_mm - 150
        keep = inside & in_front_of_goals
        strict, loose = _strict_and_loose_line_masks(ground[keep, 0], ground[keep, 1])
        seen = colours[keep]
        assert np.all(seen[strict] == LINE_BGR)
        assert np.all(seen[~loose] == CARPET_BGR)
        outside = valid & ((np.abs(ground[:, 0]) > half_x + 10)
                           | (np.abs(ground[:, 1]) > half_y + 10))
        outside &= (np.abs(ground[:, 0]) < FIELD.half_length_mm - 150) & (
            np.abs(ground[:, 1]) < half_y + 1400)
        assert np.all(colours[outside] == FLOOR_BGR)
        decided += int(strict.sum() + (~loose).sum())
    assert decided > 100000


def test_nothing_above_the_horizon_is_ground():
    scene = CameraScene(0.0, 0.0, math.pi / 2, head_pitch_rad=0.05)  # towards a touchline
    image = RENDERER.render(scene, "top")
    model = RENDERER.camera_model(scene, "top")
    v, u = np.mgrid[0:240, 0:320]
    pixels = np.stack([u, v], axis=-1).astype(float)
    distance = model.horizon_line().signed_distance_px(pixels)
    above, below = distance < -1.0, distance > 1.0
    walls, _ = RENDERER._static_background
    background = np.all(image == CEILING_BGR, axis=2)
    for _, colour in walls:
        background |= np.all(image == colour, axis=2)
    assert above.sum() > 1000 and background[above].all()
    # below it, rays that meet the floor before a wall show the ground (carpet, lines, floor)
    room_x, room_y = RENDERER._room
    ground, valid = model.back_project_pixel_to_ground(pixels)
    on_floor = below & valid & (np.abs(ground[..., 0]) < room_x - 200) & (
        np.abs(ground[..., 1]) < room_y - 200)
    beyond_walls = below & valid & (np.abs(ground[..., 1]) > room_y + 200)
    assert on_floor.sum() > 1000 and beyond_walls.sum() > 1000
    assert not background[on_floor].any()
    assert background[beyond_walls].all()


def test_resolution_scales_the_image_geometry():
    big = CameraRenderer(CameraImageParameters(width_px=640, height_px=480))
    scene, camera = MARK_VIEWS[0][1], MARK_VIEWS[0][0]
    small_centre = RENDERER.camera_model(scene, camera).project_field_to_pixel(
        np.array([MARK[0], MARK[1], 0.0]))[0]
    big_centre = big.camera_model(scene, camera).project_field_to_pixel(
        np.array([MARK[0], MARK[1], 0.0]))[0]
    assert big_centre == pytest.approx(2.0 * (small_centre + 0.5) - 0.5)
    image = big.render(scene, camera)
    assert image.shape == (480, 640, 3)
    blob = _blob(image.min(axis=2) > 180, big_centre)
    assert np.linalg.norm(blob.mean(axis=0) - big_centre) < 1.5  # 1 px at 320x240


def test_supersampling_keeps_the_geometry():
    smooth = CameraRenderer(CameraImageParameters(supersampling=3))
    scene, camera = MARK_VIEWS[0][1], MARK_VIEWS[0][0]
    image = smooth.render(scene, camera)
    model = smooth.camera_model(scene, camera)
    centre = model.project_field_to_pixel(np.array([MARK[0], MARK[1], 0.0]))[0]
    whiteness = image.min(axis=2).astype(float)
    blob = _blob(whiteness > 100, centre)
    weights = (whiteness[blob[:, 1].astype(int), blob[:, 0].astype(int)] - CARPET_BGR[0])
    centroid = (blob * weights[:, None]).sum(axis=0) / weights.sum()
    expected = _image_centroid_of_ground_shape(model, _penalty_mark_samples())
    assert np.linalg.norm(centroid - expected) < 0.3
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10  # edges are blended


# --------------------------------------------------------------------------- objects
def test_robot_shows_its_jersey_and_white_legs_where_projected():
    robot = RobotInScene(1500.0, 0.0, math.pi, RED)
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.15, robots=(robot,))
    image = RENDERER.render(scene, "top")
    model = RENDERER.camera_model(scene, "top")
    chest = model.project_field_to_pixel(np.array([1440.0, 0.0, 330.0]))[0]  # front of the jersey
    shin = model.project_field_to_pixel(np.array([1450.0, 50.0, 140.0]))[0]
    b, g, r = image[int(round(chest[1])), int(round(chest[0]))].astype(int)
    assert r > 150 and b < 60 and g < 60
    assert image[int(round(shin[1])), int(round(shin[0]))].min() > 170  # white
    # nearer objects hide farther ones: a blue robot in front covers the red one
    front = RobotInScene(1000.0, 0.0, math.pi, BLUE)
    image = RENDERER.render(dataclasses.replace(scene, robots=(robot, front)), "top")
    b, g, r = image[int(round(chest[1])), int(round(chest[0]))].astype(int)
    assert b > 150 and r < 60
    image = RENDERER.render(dataclasses.replace(scene, robots=(front, robot)), "top")
    assert np.array_equal(image[int(round(chest[1])), int(round(chest[0]))], [b, g, r])


def test_fallen_robot_lies_on_the_ground():
    standing = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.2,
                           robots=(RobotInScene(1500.0, 0.0, math.pi / 2, BLUE),))
    fallen = dataclasses.replace(standing, robots=(RobotInScene(1500.0, 0.0, math.pi / 2, BLUE,
                                                                fallen=True),))
    model = RENDERER.camera_model(standing, "top")
    knee_high = model.project_field_to_pixel(np.array([1500.0, 0.0, 250.0]))[0][1]
    for scene, expect_above in ((standing, True), (fallen, False)):
        image = RENDERER.render(scene, "top")
        empty = RENDERER.render(dataclasses.replace(scene, robots=()), "top")
        rows = np.nonzero(np.any(image != empty, axis=(1, 2)))[0]
        assert (rows.min() < knee_high - 5) == expect_above


def test_goal_posts_crossbar_and_net():
    scene = CameraScene(FIELD.half_length_mm - 2500.0, 0.0, 0.0, head_pitch_rad=0.0)
    image = RENDERER.render(scene, "top")
    model = RENDERER.camera_model(scene, "top")
    (lx, ly), (rx, ry) = FIELD.goal_post_centres(1)
    for x, y in ((lx, ly), (rx, ry)):
        pixel = model.project_field_to_pixel(np.array([x - 49.0, y, 400.0]))[0]  # front of the post
        assert image[int(round(pixel[1])), int(round(pixel[0]))].min() > 230
    bar = model.project_field_to_pixel(np.array([lx - 49.0, 0.0, FIELD.goal_height_mm - 50.0]))[0]
    assert image[int(round(bar[1])), int(round(bar[0]))].min() > 230
    net = model.project_field_to_pixel(np.array([lx + FIELD.goal_depth_mm, 300.0, 600.0]))[0]
    b, g, r = image[int(round(net[1])), int(round(net[0]))].astype(int)
    assert max(b, g, r) - min(b, g, r) < 15 and 90 < g < 200  # grey, see-through


# --------------------------------------------------------------------------- options
NOISE_SCENE = CameraScene(-1000.0, 500.0, 0.3, head_pitch_rad=0.3, ball_field_mm=(0.0, 800.0, 50.0),
                          robots=(RobotInScene(500.0, 1200.0, 2.0, RED),))


def test_rendering_is_deterministic():
    params = CameraImageParameters(noise_sigma_levels=4.0, motion_blur_px=3.0,
                                   brightness_factor=0.8)
    renderer = CameraRenderer(params)
    first = renderer.render(NOISE_SCENE, "top", np.random.default_rng(5))
    second = CameraRenderer(params).render(NOISE_SCENE, "top", np.random.default_rng(5))
    assert np.array_equal(first, second)
    other = renderer.render(NOISE_SCENE, "top", np.random.default_rng(6))
    assert not np.array_equal(first, other)
    clean = RENDERER.render(NOISE_SCENE, "top")
    assert np.array_equal(clean, RENDERER.render(NOISE_SCENE, "top", np.random.default_rng(1)))
    with pytest.raises(ValueError, match="Generator"):
        renderer.render(NOISE_SCENE, "top")


def test_noise_has_the_configured_sigma():
    clean = RENDERER.render(NOISE_SCENE, "top").astype(float)
    noisy = CameraRenderer(CameraImageParameters(noise_sigma_levels=6.0)).render(
        NOISE_SCENE, "top", np.random.default_rng(2)).astype(float)
    unclipped = (clean > 30) & (clean < 225)
    difference = (noisy - clean)[unclipped]
    assert difference.size > 100000
    assert difference.std() == pytest.approx(6.0, rel=0.1)
    assert abs(difference.mean()) < 0.1


def test_brightness_factor_scales_the_image():
    clean = RENDERER.render(NOISE_SCENE, "top").astype(float)
    for factor in (0.7, 1.3):
        image = CameraRenderer(CameraImageParameters(brightness_factor=factor)).render(
            NOISE_SCENE, "top").astype(float)
        assert np.abs(image - np.clip(np.rint(clean * factor), 0, 255)).max() <= 1.0
    dark = CameraRenderer(CameraImageParameters(brightness_factor=0.7)).render(NOISE_SCENE, "top")
    assert dark.mean() == pytest.approx(0.7 * clean.mean(), rel=0.02)


def test_motion_blur_smears_along_its_direction():
    kernel = motion_blur_kernel(5.0, 0.0)
    assert kernel.shape == (5, 5) and kernel.sum() == pytest.approx(1.0)
    assert np.count_nonzero(kernel.sum(axis=1)) == 1  # one row: horizontal
    assert np.count_nonzero(motion_blur_kernel(5.0, 90.0).sum(axis=0)) == 1  # one column
    assert np.count_nonzero(motion_blur_kernel(4.0, 45.0)) > 4  # diagonal
    clean = RENDERER.render(NOISE_SCENE, "top").astype(float)

    def gradients(image):  # energy of the differences along u and along v
        return np.square(np.diff(image, axis=1)).sum(), np.square(np.diff(image, axis=0)).sum()

    clean_u, clean_v = gradients(clean)
    for direction_deg, smeared_along_u in ((0.0, True), (90.0, False)):
        blurred = CameraRenderer(CameraImageParameters(
            motion_blur_px=7.0, motion_blur_direction_deg=direction_deg)).render(
            NOISE_SCENE, "top").astype(float)
        blur_u, blur_v = gradients(blurred)
        ratio_u, ratio_v = blur_u / clean_u, blur_v / clean_v
        assert ratio_u < 0.7 and ratio_v < 0.7  # edges soften
        if smeared_along_u:
            assert ratio_u < 0.5 * ratio_v
        else:
            assert ratio_v < 0.5 * ratio_u
        assert blurred.mean() == pytest.approx(clean.mean(), rel=0.02)


def test_yuv422_output():
    bgr = RENDERER.render(NOISE_SCENE, "bottom")
    yuv = CameraRenderer(CameraImageParameters(output_format="yuv422")).render(
        NOISE_SCENE, "bottom")
    assert yuv.shape == (240, 320, 2) and yuv.dtype == np.uint8
    b, g, r = (bgr[..., i].astype(float) for i in range(3))
    assert np.abs(yuv[..., 0] - (0.299 * r + 0.587 * g + 0.114 * b)).max() <= 1.0  # full range
    back = yuv422_to_bgr(yuv).astype(int)
    flat = np.all(bgr[:, ::2] == bgr[:, 1::2], axis=2)  # both pixels of a pair alike
    assert flat.mean() > 0.9
    assert np.abs(back[:, ::2][flat] - bgr[:, ::2][flat]).max() <= 3
    carpet = np.all(bgr == CARPET_BGR, axis=2)
    u_of_carpet = yuv[:, 0::2, 1][carpet[:, 0::2] & carpet[:, 1::2]]
    assert np.all(u_of_carpet < 128)  # green: U and V below grey


def test_parameters_are_validated_strictly():
    params = load_parameters(CameraImageParameters, {"width_px": 640, "height_px": 480,
                                                     "noise_sigma_levels": 2.0}, "Camera")
    assert (params.width_px, params.height_px, params.noise_sigma_levels) == (640, 480, 2.0)
    for bad in ({"noise": 1.0}, {"width_px": 320.5}, {"output_format": "rgb"},
                {"brightness_factor": 0.0}, {"noise_sigma_levels": -1.0}, {"motion_blur_px": -2.0},
                {"supersampling": 5}, {"horizontal_opening_deg": 0.0},
                {"output_format": "yuv422", "width_px": 321}):
        with pytest.raises(ParameterError):
            load_parameters(CameraImageParameters, bad, "Camera")
    with pytest.raises(ValueError):
        RENDERER.render(NOISE_SCENE, "left")


def test_scene_from_snapshot():
    snapshot = SceneSnapshot(own_pose_field=Pose2D(100.0, -200.0, 0.5), head_yaw_rad=0.3,
                             ball_field_mm=Vec3(1000.0, 0.0, 50.0),
                             robots=[SceneRobot(1, 1, Pose2D(-4000.0, 0.0, 0.0), False),
                                     SceneRobot(1, 3, Pose2D(-1000.0, 0.0, 0.0), False),
                                     SceneRobot(2, 2, Pose2D(2000.0, 500.0, 3.0), True),
                                     SceneRobot(2, 1, Pose2D(4000.0, 0.0, 3.0), False)])
    scene = scene_from_snapshot(snapshot, head_pitch_rad=0.25)
    assert (scene.x_mm, scene.y_mm, scene.theta_rad) == (100.0, -200.0, 0.5)
    assert (scene.head_yaw_rad, scene.head_pitch_rad) == (0.3, 0.25)
    assert scene.ball_field_mm == (1000.0, 0.0, 50.0)
    assert [r.jersey_bgr for r in scene.robots] == [
        JERSEY_BGR[TeamColour.YELLOW], BLUE, RED, JERSEY_BGR[TeamColour.BLACK]]
    assert [r.fallen for r in scene.robots] == [False, False, True, False]
    assert RENDERER.render(scene, "top").shape == (240, 320, 3)


def test_random_scenes_render_and_bench_reports_ms():
    rng = np.random.default_rng(9)
    for _ in range(20):
        scene = random_scene(rng)
        for camera in ("top", "bottom"):
            image = RENDERER.render(scene, camera)
            assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    assert bench_render((160, 120), 4) > 0.0
    assert bench_render("64x48", 2, output_format="yuv422") > 0.0
