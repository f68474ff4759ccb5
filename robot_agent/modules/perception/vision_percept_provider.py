"""VisionPerceptProvider: the vision pipeline as a module of the cognition cycle.

Runs robot_agent.vision.pipeline on every image of the tick (one camera per tick when the
cameras alternate, both otherwise) and merges the percepts: balls, posts, crossings,
robots and lines of both images are kept, of two centre circles or penalty marks the one
with the smaller covariance. Images marked without field features (a scenario test's
switch) give the ball and robots only. All percepts are in the robot frame.

The vision's covariances hold the pixel errors only; the camera matrix itself is uncertain
too (the inertial filter's roll and pitch are off by a few mrad on a walking robot, more
on a pushed one). A pitch error moves a ground point along its line of sight by
(d^2 + h^2) / h per radian (d the distance, h the camera height: 190 mm at 3 m for
0.01 rad), the same error for every percept of the image, so each point percept's
covariance gets that range variance for ``camera_tilt_std_rad``. Debug output
``image_layer``: per camera, the image with scan samples, field boundary and percepts
drawn on it, computed only when someone subscribed.
"""

from __future__ import annotations

from msgspec import Struct, structs

from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.hardware.camera_hardware import CameraImages
from robot_agent.representations import (
    BallPercepts,
    CenterCirclePercepts,
    FieldLinePercepts,
    GoalPostPercepts,
    LineCrossingPercepts,
    PenaltyMarkPercepts,
    RobotPercepts,
)
from robot_agent.vision.percepts import VisionPercepts
from robot_agent.vision.pipeline import (
    ClassifierName,
    VisionParameters,
    VisionPipeline,
    draw_debug_layer,
)


class VisionPerceptParameters(Struct, frozen=True, forbid_unknown_fields=True):
    classifier: ClassifierName = "table"  # "tableless": the field-relative classifier
    vision: VisionParameters = VisionParameters()
    camera_tilt_std_rad: float = 0.006  # the camera matrix's roll / pitch error (see above)

    def __post_init__(self) -> None:
        if self.classifier not in ("table", "tableless"):
            raise ValueError("classifier must be 'table' or 'tableless'")
        if not self.camera_tilt_std_rad >= 0:
            raise ValueError("camera_tilt_std_rad must be >= 0")


def with_tilt_covariance(percept, camera_height_mm: float, tilt_std_rad: float):
    """The point percept with the range variance of a camera tilt error added."""
    x, y = percept.position_robot_mm
    distance_sq = x * x + y * y
    if distance_sq < 1.0 or tilt_std_rad == 0.0:
        return percept
    range_var = ((distance_sq + camera_height_mm ** 2) / camera_height_mm * tilt_std_rad) ** 2
    xx, xy, yy = percept.covariance_robot_mm2
    share = range_var / distance_sq  # along the unit direction (x, y) / d
    return structs.replace(percept, covariance_robot_mm2=(
        xx + share * x * x, xy + share * x * y, yy + share * y * y))


def with_camera_uncertainty(percepts: VisionPercepts, camera_height_mm: float,
                            tilt_std_rad: float) -> VisionPercepts:
    """Every point percept of one image with the camera tilt's range variance."""
    def widen(items):
        return tuple(with_tilt_covariance(item, camera_height_mm, tilt_std_rad) for item in items)

    circle, mark = percepts.circle.circle, percepts.penalty_mark.mark
    return structs.replace(
        percepts,
        balls=BallPercepts(balls=widen(percepts.balls.balls)),
        goal_posts=GoalPostPercepts(posts=widen(percepts.goal_posts.posts)),
        crossings=LineCrossingPercepts(crossings=widen(percepts.crossings.crossings)),
        robots=RobotPercepts(robots=widen(percepts.robots.robots)),
        circle=CenterCirclePercepts(circle=None if circle is None else
                                    with_tilt_covariance(circle, camera_height_mm, tilt_std_rad)),
        penalty_mark=PenaltyMarkPercepts(mark=None if mark is None else
                                         with_tilt_covariance(mark, camera_height_mm, tilt_std_rad)))


def _trace_mm2(percept) -> float:
    return percept.covariance_robot_mm2[0] + percept.covariance_robot_mm2[2]


def _smaller(a, b):
    """The percept with the smaller covariance trace (None when neither is there)."""
    if a is None or b is None:
        return a if b is None else b
    return a if _trace_mm2(a) <= _trace_mm2(b) else b


def merge_percepts(results: list[VisionPercepts]) -> VisionPercepts:
    """One set of percepts from the images of one tick (see the module doc)."""
    if len(results) == 1:
        return results[0]
    circle = penalty_mark = None
    for result in results:
        circle = _smaller(circle, result.circle.circle)
        penalty_mark = _smaller(penalty_mark, result.penalty_mark.mark)
    return VisionPercepts(
        balls=BallPercepts(balls=tuple(b for r in results for b in r.balls.balls)),
        goal_posts=GoalPostPercepts(posts=tuple(p for r in results for p in r.goal_posts.posts)),
        crossings=LineCrossingPercepts(
            crossings=tuple(c for r in results for c in r.crossings.crossings)),
        robots=RobotPercepts(robots=tuple(x for r in results for x in r.robots.robots)),
        lines=FieldLinePercepts(lines=tuple(x for r in results for x in r.lines.lines)),
        circle=CenterCirclePercepts(circle=circle),
        penalty_mark=PenaltyMarkPercepts(mark=penalty_mark))


class VisionPerceptProvider(Module):
    REQUIRES = (CameraImages,)
    PROVIDES = (BallPercepts, GoalPostPercepts, LineCrossingPercepts, RobotPercepts,
                FieldLinePercepts, CenterCirclePercepts, PenaltyMarkPercepts)
    Parameters = VisionPerceptParameters
    DEBUG_OUTPUTS = ("image_layer",)

    def __init__(self, params: VisionPerceptParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.pipeline = VisionPipeline(params.vision, params.classifier)

    def provide(self, inputs: Inputs):
        captured = inputs[CameraImages]
        images = captured.images
        layer = self.debug_requested("image_layer")
        results = [self.pipeline.process(image.image_bgr, image.camera_model, debug=layer)
                   for image in images]
        results = [with_camera_uncertainty(result, float(image.camera_model.position_field_mm[2]),
                                           self.params.camera_tilt_std_rad)
                   for image, result in zip(images, results)]
        if layer:
            self.debug("image_layer", {
                image.camera: draw_debug_layer(image.image_bgr, result, image.camera_model)
                for image, result in zip(images, results)})
        merged = merge_percepts(results) if results else VisionPercepts()
        if not captured.field_features_visible:
            return (merged.balls, GoalPostPercepts(), LineCrossingPercepts(), merged.robots,
                    FieldLinePercepts(), CenterCirclePercepts(), PenaltyMarkPercepts())
        return (merged.balls, merged.goal_posts, merged.crossings, merged.robots, merged.lines,
                merged.circle, merged.penalty_mark)
