"""RobotStack: the whole robot software of one robot, pure (no transport, no wall clock).

``tick(frame)`` runs the simulated hardware layer, then on cognition ticks the cognition
cycle, then the motion cycle, and returns what the robot sends back (StackOutput). The
cycles share one blackboard: what one cycle provides is an input of the other (the
motion cycle sees the MotionRequest of this tick's cognition; cognition sees the
odometry of the last motion tick), and such cross-cycle representations start at their
defaults. Same frames in, same outputs out: the only randomness is the generator
``numpy.random.default_rng([seed, team, player])`` of the percept oracle or, with
``perception="vision"``, of the camera images' noise.

Parameters: every module's block has defaults; one JSON object per robot overrides them,
keyed by module name (plus ``PerceptOracle``, or ``CameraHardware`` with vision, for the
hardware layer)::

    {"DortmundWalkProvider": {"walking": {"maxSpeedXForward": 0.2}},
     "PerceptOracle": {"ball": {"max_range_mm": 4000.0}}}

Unknown blocks or keys are errors naming the file, the block and the key.

The walk is the Dortmund motion engine (``robot_agent.motion_engine.provider``), chosen by
the match's physics (:func:`motion_modules_for`): on the articulated robot (``dynamic``) the
sensor variant closes its loops over the measured joints, FSRs and IMU (heading control
and fall detection by default; the ZMP observer, GyroTilt and step adaptation where the
walking parameters turn them on), and its joint targets drive the body. On the kinematic
body the engine runs open loop on its own plan
(its planned torso motion moves the body): that body's sensors are synthesized (joint
angles echo the commanded targets, the FSR load follows a fixed gait clock that is not
the engine's step phase, the accelerometer shows the body's planar acceleration as tilt),
so feeding them back would only inject made-up errors into the ZMP observer and the fall
detection; the world's fall flag holds the motion while the world lays the body down and
stands it up again.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
from msgspec import Struct

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import MotionOutput, RobotBeliefs, SensorFrame
from robot_agent.framework import (
    DebugChannel,
    Module,
    ModuleContext,
    ModuleTiming,
    ParameterError,
    Recorder,
    Scheduler,
    SchedulerError,
    Stopwatch,
    load_parameters,
)
from robot_agent.hardware.percept_oracle import PerceptOracle, PerceptOracleParameters
from robot_agent.hardware.sim_hardware import SimHardware
from robot_agent.modules.cognition.ball_model_provider import BallModelProvider
from robot_agent.modules.cognition.behaviour_control import BehaviourControl
from robot_agent.modules.cognition.game_state_provider import GameStateProvider
from robot_agent.modules.cognition.gc_return_provider import GcReturnProvider
from robot_agent.modules.cognition.robot_beliefs_provider import RobotBeliefsProvider
from robot_agent.modules.cognition.robot_map_provider import RobotMapProvider
from robot_agent.modules.cognition.role_provider import RoleProvider
from robot_agent.modules.cognition.self_locator import SelfLocator
from robot_agent.modules.cognition.tactic_symbols_provider import TacticSymbolsProvider
from robot_agent.modules.cognition.team_ball_model_provider import TeamBallModelProvider
from robot_agent.modules.cognition.team_message_provider import TeamMessageProvider
from robot_agent.modules.cognition.team_robot_map_provider import TeamRobotMapProvider
from robot_agent.modules.cognition.teammate_data_provider import TeammateDataProvider
from robot_agent.modules.cognition.teammates_ball_provider import TeammatesBallProvider
from robot_agent.modules.motion.head_joint_request_provider import (
    HeadJointRequestProvider,
)
from robot_agent.modules.motion.motion_output_provider import MotionOutputProvider
from robot_agent.motion_engine.provider import DortmundWalkProvider, DortmundWalkSensorProvider
from robot_agent.representations import (
    GameState,
    GcReturnOutput,
    TeammateData,
    TeamMessageOutput,
)

MOTION_MODULES: tuple[type[Module], ...] = (
    DortmundWalkProvider, HeadJointRequestProvider, MotionOutputProvider)
DYNAMIC_MOTION_MODULES: tuple[type[Module], ...] = (
    DortmundWalkSensorProvider, HeadJointRequestProvider, MotionOutputProvider)
COGNITION_MODULES: tuple[type[Module], ...] = (
    GameStateProvider, TeammateDataProvider, TeammatesBallProvider, SelfLocator,
    BallModelProvider, RobotMapProvider, TeamBallModelProvider, TeamRobotMapProvider,
    RoleProvider, TacticSymbolsProvider, BehaviourControl, RobotBeliefsProvider,
    TeamMessageProvider, GcReturnProvider)
# The hardware layer's parameter block per perception mode (the rest are module blocks).
HARDWARE_BLOCKS = {"oracle": "PerceptOracle", "vision": "CameraHardware"}


class StackOutput(Struct, frozen=True):
    motion: MotionOutput
    team_message: bytes | None
    gc_return: bytes | None
    beliefs: RobotBeliefs | None  # cognition ticks only
    dropped: dict[str, int]  # cumulative malformed inputs: "game_controller", "team_message"


def motion_modules_for(config: MatchConfig) -> tuple[type[Module], ...]:
    """The motion cycle for the match's physics (see the module doc)."""
    return DYNAMIC_MOTION_MODULES if config.physics == "dynamic" else MOTION_MODULES


def cognition_modules_for(config: MatchConfig) -> tuple[type[Module], ...]:
    """The cognition cycle: with ``perception="vision"`` the vision modules first (imported
    only then: their compiled kernels bring numba, about 57 MB per robot process)."""
    if config.perception != "vision":
        return COGNITION_MODULES
    from robot_agent.modules.perception.vision_percept_provider import VisionPerceptProvider
    return (VisionPerceptProvider, *COGNITION_MODULES)


def load_parameter_file(path: str | Path) -> dict[str, Any]:
    """The override blocks of one robot's JSON parameter file (validated by RobotStack)."""
    try:
        data = msgspec.json.decode(Path(path).read_bytes())
    except msgspec.DecodeError as error:
        raise ParameterError(f"{path}: not valid JSON: {error}") from None
    except OSError as error:
        raise ParameterError(f"{path}: {error.strerror}") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ParameterError(f"{path}: expected an object of parameter blocks (objects) "
                             f"keyed by module name")
    return data


class RobotStack:
    def __init__(self, team: int, player: int, seed: int, config: MatchConfig,
                 parameters: Mapping[str, Mapping[str, Any]] | None = None,
                 parameter_file: str | Path | None = None,
                 motion_modules: Sequence[type[Module]] | None = None,
                 cognition_modules: Sequence[type[Module]] | None = None,
                 field: FieldDimensions = FIELD) -> None:
        """``parameters`` (or the JSON ``parameter_file``) override module defaults;
        ``motion_modules`` and ``cognition_modules`` default to :func:`motion_modules_for`
        and :func:`cognition_modules_for` of the config."""
        if parameters is not None and parameter_file is not None:
            raise ValueError("give parameters or parameter_file, not both")
        source = "parameters"
        if parameter_file is not None:
            parameters, source = load_parameter_file(parameter_file), str(parameter_file)
        parameters = dict(parameters or {})
        if motion_modules is None:
            motion_modules = motion_modules_for(config)
        if cognition_modules is None:
            cognition_modules = cognition_modules_for(config)
        hardware_block = HARDWARE_BLOCKS[config.perception]
        known = [cls.name() for cls in (*motion_modules, *cognition_modules)] + [hardware_block]
        unknown = sorted(set(parameters) - set(known))
        if unknown:
            raise ParameterError(f"{source}: unknown parameter block {unknown[0]!r} "
                                 f"(modules: {', '.join(known)})")

        self.team, self.player = team, player
        self.debug = DebugChannel()
        context = ModuleContext(team=team, player=player, config=config, field=field,
                                debug=self.debug)
        rng = np.random.default_rng([seed, team, player])
        if config.perception == "vision":
            from robot_agent.hardware.camera_hardware import (  # numba: only with vision
                CameraHardware,
                CameraHardwareParameters,
            )
            camera_params = load_parameters(CameraHardwareParameters,
                                            parameters.get(hardware_block), hardware_block, source)
            self.hardware = SimHardware(CameraHardware(camera_params, rng, field))
        else:
            oracle_params = load_parameters(PerceptOracleParameters,
                                            parameters.get(hardware_block), hardware_block, source)
            self.hardware = SimHardware(PerceptOracle(oracle_params, rng, field))
        self._sense_time = {"motion_tick": Stopwatch(), "cognition_tick": Stopwatch()}

        motion = [cls.create(context, parameters.get(cls.name()), source) for cls in motion_modules]
        cognition = [cls.create(context, parameters.get(cls.name()), source)
                     for cls in cognition_modules]
        for module in (*motion, *cognition):
            self.debug.declare(module.debug_names())
        motion_provides = {kind for cls in motion_modules for kind in cls.PROVIDES}
        cognition_provides = {kind for cls in cognition_modules for kind in cls.PROVIDES}
        hw_tick, hw_cognition = SimHardware.TICK_PROVIDES, self.hardware.cognition_provides
        self.cognition = Scheduler("cognition", cognition,
                                   (*hw_tick, *hw_cognition, *motion_provides))
        self.motion = Scheduler("motion", motion, (*hw_tick, *cognition_provides))
        if MotionOutput not in self.motion.provided:
            raise SchedulerError("motion cycle: no module provides MotionOutput")

        # Cross-cycle inputs start at their defaults (read before the other cycle ran).
        self.board: dict[type, Any] = {}
        for kind in (self.motion.read_inputs & cognition_provides) | (
                self.cognition.read_inputs & motion_provides):
            try:
                self.board[kind] = kind()
            except TypeError:
                raise SchedulerError(f"{kind.__name__} is read across cycles and needs a "
                                     f"default for every field") from None

    # ----------------------------------------------------------------------- cycles
    def tick(self, frame: SensorFrame) -> StackOutput:
        board = self.board
        start = time.thread_time()
        for representation in self.hardware.sense(frame):
            board[type(representation)] = representation
        self._sense_time["cognition_tick" if frame.cognition else "motion_tick"].add(
            (time.thread_time() - start) * 1000.0)
        beliefs = team_message = gc_return = None
        if frame.cognition:
            self.cognition.run(board)
            beliefs = board.get(RobotBeliefs)
            team_message = _payload(board.get(TeamMessageOutput))
            gc_return = _payload(board.get(GcReturnOutput))
        self.motion.run(board)
        return StackOutput(motion=board[MotionOutput], team_message=team_message,
                           gc_return=gc_return, beliefs=beliefs, dropped=self.dropped())

    def dropped(self) -> dict[str, int]:
        game = self.board.get(GameState)
        team = self.board.get(TeammateData)
        return {"game_controller": game.dropped_packets if game else 0,
                "team_message": team.dropped_messages if team else 0}

    # ----------------------------------------------------------------------- introspection
    def timings(self) -> dict[str, dict[str, ModuleTiming]]:
        """Per cycle, per module: last / mean / max ms and run count; ``hardware`` holds the
        simulated hardware layer per kind of tick (the percept oracle on cognition ticks)."""
        return {"hardware": {kind: watch.timing() for kind, watch in self._sense_time.items()},
                "motion": self.motion.timings(), "cognition": self.cognition.timings()}

    def representation(self, kind: type) -> Any:
        """The latest value of a representation (for tests, dashboards, recording)."""
        return self.board.get(kind)

    def set_recorder(self, recorder: Recorder | None) -> None:
        """Called after every module run with (module name, its inputs, its outputs)."""
        self.motion.recorder = self.cognition.recorder = recorder


def _payload(output: Any) -> bytes | None:
    return None if output is None else output.payload
