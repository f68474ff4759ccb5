"""VisionPerceptProvider: the vision pipeline as a module of the cognition cycle.

Runs robot_agent.vision.pipeline on every image of the tick (one camera per tick when the
cameras alternate, both otherwise) and merges the percepts: balls, posts, crossings,
robots and lines of both images are kept, of two centre circles or penalty marks the one
with the smaller covariance. Images marked without field features (a scenario test's
switch) give the ball and robots only. All percepts are in the robot frame. Debug output
``image_layer``: per camera, the image with scan samples, field boundary and percepts
drawn on it, computed only when someone subscribed.
"""

from __future__ import annotations

from msgspec import Struct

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

    def __post_init__(self) -> None:
        if self.classifier not in ("table", "tableless"):
            raise ValueError("classifier must be 'table' or 'tableless'")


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
