"""Simulated Nao cameras: the camera model (reusable by the vision) and the renderer.

- camera_model: intrinsics, Nao camera extrinsics, projection, back-projection, horizon.
- field_texture: exact line classification of ground points and the carpet texture.
- scene: CameraScene (what is drawn) and scene_from_snapshot (hardware layer only).
- renderer: CameraImageParameters, CameraRenderer, bench_render.
"""

from robot_agent.hardware.camera.camera_model import (
    BOTTOM_CAMERA,
    CAMERA_MOUNTS,
    TOP_CAMERA,
    CameraIntrinsics,
    CameraModel,
    CameraMount,
    HorizonLine,
)
from robot_agent.hardware.camera.renderer import (
    CameraImageParameters,
    CameraRenderer,
    bench_render,
    random_scene,
)
from robot_agent.hardware.camera.scene import (
    CameraScene,
    RobotInScene,
    default_jersey_bgr,
    scene_from_snapshot,
)

__all__ = [
    "BOTTOM_CAMERA", "CAMERA_MOUNTS", "TOP_CAMERA", "CameraImageParameters", "CameraIntrinsics",
    "CameraModel", "CameraMount", "CameraRenderer", "CameraScene", "HorizonLine", "RobotInScene",
    "bench_render", "default_jersey_bgr", "random_scene", "scene_from_snapshot",
]
