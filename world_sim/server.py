"""The world process: owns sim time, steps physics, plays the network, records the match.

One loop iteration is one 10 ms motion tick k:
1. apply control requests and joins that arrived since the last tick;
2. send every active robot its SensorFrame for k (team messages and game-controller
   packets that arrived by k inside it, a scene snapshot on cognition ticks) and the game
   controller its GcInput for k;
3. collect the answers for k: ``lockstep`` waits for all of them up to a wall-clock
   deadline (a late participant is lagging, its last answer is reused); ``realtime``
   waits until the tick's wall-clock slot ends (late robots lose the frame);
4. apply the answers in a fixed order (robots by team and player, then the game
   controller), step physics, publish and record ground truth.
Everything that goes in or out is recorded in that order, so lockstep is reproducible.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import zenoh

from game_controller.summary import GcSummaryBuilder
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import COGNITION_EVERY_TICKS, MOTION_TICK_MS, MatchConfig
from match_runtime.field import sideline_pose
from match_runtime.keys import KeySpace, parse_robot_key
from match_runtime.recorder import MatchRecorder
from match_runtime.transport import declare_publisher, decoding_handler
from teamcomm.team_message import TeamMessageError
from teamcomm.team_message import decode as decode_team_message
from world_sim.channel import ChannelModel, match_channel_config
from world_sim.nao_model import JOINT_INDEX
from world_sim.odometry_slip import OdometrySlipParams
from world_sim.physics import PhysicsParams, PhysicsWorld
from world_sim.referee_facts import RefereeFactsTracker, RobotFactsTracker

log = logging.getLogger(__name__)

RESEND_INTERVAL_S = 0.2  # lockstep: re-send a tick's input to a silent participant
STATUS_EVERY_TICKS = 100  # status line and log flush once per sim second
REALTIME_MAX_BEHIND_S = 0.5  # realtime: re-anchor the pacing when this far behind
GC = (0, 0)
GC_COMMAND_TYPES = typing.get_args(m.GcCommand)
# control requests addressed to one robot (refused for a robot not in the match)
ROBOT_REQUEST_TYPES = (m.TeleportRobot, m.PushRobot, m.PressChestButton, m.SetFieldFeatures, m.MirrorBelief)

EXIT_OK = 0
EXIT_STARTUP_TIMEOUT = 3


@dataclass
class Participant:
    """Book-keeping of one robot or the game controller, as the world sees it."""

    team: int
    player: int
    active: bool = False
    incarnation: int = -1
    answers: dict[int, Any] = field(default_factory=dict)  # tick -> fresh answer
    last_answer: Any = None
    fresh: Any = None  # the answer of the current tick, None when it did not arrive
    motion_cycles: int = 0
    cognition_cycles: int = 0
    lagging: int = 0
    lagging_now: bool = False
    crashes: int = 0
    restarts: int = 0
    awaiting_restart: bool = False
    dropped: dict[str, int] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return "gc" if self.team == 0 else f"{self.team}.{self.player}"


class WorldServer:
    def __init__(self, config: MatchConfig, session: zenoh.Session) -> None:
        self.config = config
        self.session = session
        self.keys = KeySpace(config.match_id)
        self.robot_ids = config.robots()
        # a match's kinematic bodies slip as the DART Nao does (its odometry is not the truth)
        self.physics = PhysicsWorld(self.robot_ids, PhysicsParams(fidelity=config.physics,
                                                                  odometry_slip=OdometrySlipParams()),
                                    seed=config.seed)
        self.facts_tracker = RefereeFactsTracker()
        self.robot_facts = RobotFactsTracker()
        self.gc_summary = GcSummaryBuilder(config.rules)
        self.channel = ChannelModel(config.seed, config=match_channel_config(config))
        self._gc_team_numbers = {1: config.team_numbers[0], 2: config.team_numbers[1]}
        self.recorder = MatchRecorder(config.log_path, config.match_id) if config.log_path else None
        self.drops = codec.DropCounter()
        self.security_rejections: dict[str, int] = {}  # relay check: sender identity against the key
        self.participants: dict[tuple[int, int], Participant] = {
            rid: Participant(*rid) for rid in self.robot_ids}
        self.participants[GC] = Participant(0, 0)
        self.message_counts: dict[str, int] = {}
        self.tick = 0
        self.paused = config.start_paused
        self.steps_left = 0
        self.stop_reason: str | None = None
        self.score: tuple[int, int] = (0, 0)
        self.game_state = "initial"
        self.beliefs: dict[str, m.RobotBeliefs] = {}
        self.truth: m.GroundTruth | None = None
        self.facts = self.facts_tracker.update(
            self.physics.ball_position_mm(), self.physics.ball_velocity_mmps(), [])
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self._joins: list[m.Hello] = []
        self._controls: queue.Queue = queue.Queue()
        self._pending_steps: list[tuple[zenoh.Query, int]] = []
        self._gc_packets: list[tuple[int, bytes]] = []  # (arrival ms, packet)
        self._return_packets: list[tuple[int, m.ReturnPacket]] = []
        self._gc_commands: list[m.SetGameState] = []
        self._team_messages_sent = [0, 0]
        self._team_message_sizes: list[list[int]] = [[], []]
        self._chest_presses = {rid: 0 for rid in self.robot_ids}
        self._field_features_visible = {rid: True for rid in self.robot_ids}  # SetFieldFeatures
        self._mirror_belief: set[tuple[int, int]] = set()  # MirrorBelief: in the next cognition frame
        self._wall_start = time.monotonic()
        for team, player in self.robot_ids:
            self.physics.set_robot_pose(team, player, sideline_pose(team, player))
            self.physics.set_robot_active(team, player, False)
        self._declare()

    # ------------------------------------------------------------------ zenoh wiring
    def _declare(self) -> None:
        keys, session = self.keys, self.session
        realtime = self.config.mode == "realtime"
        self._sensor_pubs = {rid: declare_publisher(session, keys.robot_sensors(*rid), drop_when_congested=realtime)
                             for rid in self.robot_ids}
        self._gc_input_pub = declare_publisher(session, keys.gc_input)
        self._truth_pub = declare_publisher(session, keys.ground_truth, drop_when_congested=True)
        self._status_pub = declare_publisher(session, keys.match_status)
        self._teamcomm_pub = declare_publisher(session, keys.teamcomm_stats)
        self._subscribers = [
            session.declare_subscriber(keys.robot_answer_any,
                                       decoding_handler(codec.ROBOT_ANSWER, self.drops, self._on_robot_answer)),
            session.declare_subscriber(keys.gc_answer,
                                       decoding_handler(codec.GC_ANSWER, self.drops, self._on_gc_answer)),
            session.declare_subscriber(keys.robot_hello_any,
                                       decoding_handler(codec.HELLO, self.drops, self._on_hello)),
            session.declare_subscriber(keys.gc_hello,
                                       decoding_handler(codec.HELLO, self.drops, self._on_hello)),
        ]
        self._queryable = session.declare_queryable(keys.world_control, self._on_control)

    def _on_robot_answer(self, key: str, answer: m.RobotAnswer) -> None:
        parsed = parse_robot_key(self.keys.relative(key))
        rid = (answer.team, answer.player)
        if parsed is None or parsed[:2] != rid or rid not in self.participants:
            self.drops.drop(key, f"answer of robot {rid} on the key of another robot")
            self._security_reject("answer_identity", key, f"answer claims to be robot {rid}")
            if answer.team in (1, 2):
                self.channel.record_rejected(answer.team)
            return
        self._store_answer(rid, answer)

    def _on_gc_answer(self, _key: str, answer: m.GcAnswer) -> None:
        self._store_answer(GC, answer)

    def _store_answer(self, rid: tuple[int, int], answer: Any) -> None:
        with self._arrived:
            participant = self.participants[rid]
            if answer.tick >= self.tick and (rid == GC or answer.incarnation == participant.incarnation):
                participant.answers[answer.tick] = answer
                self._arrived.notify_all()

    def _on_hello(self, key: str, hello: m.Hello) -> None:
        rid = (hello.team, hello.player)
        if rid not in self.participants or (hello.role == "gc") != (rid == GC):
            self.drops.drop(key, f"hello from unknown participant {rid}")
            return
        if key != (self.keys.gc_hello if rid == GC else self.keys.robot_hello(*rid)):
            self.drops.drop(key, f"hello of {rid} on the key of another participant")
            self._security_reject("hello_identity", key, f"hello claims to be {hello.role} {rid}")
            return
        with self._arrived:
            self._joins.append(hello)
            self._arrived.notify_all()

    def _on_control(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        try:
            request = codec.CONTROL_REQUEST.decode(query.payload.to_bytes() if query.payload else b"")
        except codec.DecodeError as error:
            self.drops.drop(key, str(error))
            self._reply(query, False, f"bad request: {error}")
            return
        if isinstance(request, m.QueryState):
            with self._lock:
                state = m.WorldState(self.truth, dict(self.beliefs), self.score, self.game_state, self.paused)
            query.reply(key, codec.WORLD_STATE.encode(state))
            return
        if isinstance(request, m.ParticipantDown):
            with self._arrived:
                participant = self.participants.get((request.team, request.player))
                if participant is not None and participant.active:
                    participant.active = False
                    participant.crashes += 1
                    log.warning("robot %s is down at tick %d: %s", participant.name, self.tick, request.reason)
                if participant is not None:
                    participant.awaiting_restart = request.restarting
                self._arrived.notify_all()
            self._reply(query, True, "noted")
            return
        self._controls.put((request, query))
        with self._arrived:
            self._arrived.notify_all()

    def _reply(self, query: zenoh.Query, ok: bool, message: str) -> None:
        query.reply(str(query.key_expr), codec.CONTROL_REPLY.encode(m.ControlReply(ok, message, self.tick)))

    # ------------------------------------------------------------------ recording
    def _publish(self, publisher: zenoh.Publisher, key: str, message_codec: codec.Codec, message: Any) -> None:
        publisher.put(message_codec.encode(message))
        self._record(key, message)

    def _record(self, key: str, message: Any, wall_clock: bool = False) -> None:
        relative = self.keys.relative(key)
        self.message_counts[relative] = self.message_counts.get(relative, 0) + 1
        if self.recorder is not None:
            self.recorder.record(key, self.sim_time_ms, message, wall_clock)

    @property
    def sim_time_ms(self) -> int:
        return self.tick * MOTION_TICK_MS

    # ------------------------------------------------------------------ participants
    def _apply_joins(self) -> None:
        with self._lock:
            joins, self._joins = self._joins, []
        for hello in joins:
            participant = self.participants[(hello.team, hello.player)]
            if hello.incarnation <= participant.incarnation and participant.active:
                continue
            if participant.incarnation >= 0 and hello.incarnation > participant.incarnation:
                participant.restarts += 1
                log.info("%s rejoined (incarnation %d)", participant.name, hello.incarnation)
            with self._lock:
                participant.active = True
                participant.awaiting_restart = False
                participant.incarnation = max(participant.incarnation, hello.incarnation)
                participant.answers.clear()
                participant.last_answer = None
            # joins depend on process start-up timing (and carry a pid): not match content
            self._record(self.keys.gc_hello if participant.team == 0
                         else self.keys.robot_hello(hello.team, hello.player), hello, wall_clock=True)

    def wait_for_participants(self) -> bool:
        deadline = time.monotonic() + self.config.startup_timeout_s
        while True:
            self._apply_joins()
            missing = [p.name for p in self.participants.values() if not p.active]
            if not missing:
                return True
            if time.monotonic() > deadline:
                log.error("start-up timeout: no hello from %s", ", ".join(missing))
                return False
            with self._arrived:
                self._arrived.wait(0.1)

    # ------------------------------------------------------------------ one tick
    def _frame_for(self, rid: tuple[int, int], team_messages: list, gc_packets: list[bytes],
                   cognition: bool) -> m.SensorFrame:
        snapshot = None
        if cognition:
            last = self.participants[rid].last_answer
            others = [m.SceneRobot(t.team, t.player, t.pose_field, t.fallen)
                      for t in self.truth.robots if (t.team, t.player) != rid]
            if self.physics.fidelity == "dynamic":
                joints = self.physics.sensor_truth(*rid).joint_angles_rad
                head_yaw, head_pitch = joints[JOINT_INDEX["HeadYaw"]], joints[JOINT_INDEX["HeadPitch"]]
            else:
                head_yaw = last.motion.head_yaw_rad if last is not None else 0.0
                head_pitch = last.motion.head_pitch_rad if last is not None else 0.0
            snapshot = m.SceneSnapshot(
                own_pose_field=self.physics.robot_pose(*rid),
                head_yaw_rad=head_yaw,
                ball_field_mm=self.truth.ball_field_mm, robots=others,
                head_pitch_rad=float(head_pitch),
                torso_height_mm=self.physics.torso_height_m(*rid) * 1000.0,
                field_features_visible=self._field_features_visible[rid])
        mirror = cognition and rid in self._mirror_belief
        if mirror:
            self._mirror_belief.discard(rid)
        presses, self._chest_presses[rid] = self._chest_presses[rid], 0
        readings = self.physics.sensors(*rid)
        return m.SensorFrame(self.tick, self.sim_time_ms, cognition, self.physics.is_fallen(*rid),
                             team_messages, gc_packets, snapshot, **readings.frame_fields(),
                             chest_button_presses=presses, mirror_belief=mirror)

    def _due(self, pending: list[tuple[int, Any]]) -> tuple[list[Any], list[tuple[int, Any]]]:
        now = self.sim_time_ms
        return [item for at, item in pending if at <= now], [(at, item) for at, item in pending if at > now]

    def _send_inputs(self) -> dict[tuple[int, int], bytes]:
        cognition = self.tick % COGNITION_EVERY_TICKS == 0
        team_due = self.channel.due(self.sim_time_ms)
        gc_due, self._gc_packets = self._due(self._gc_packets)
        returns_due, self._return_packets = self._due(self._return_packets)
        sent: dict[tuple[int, int], bytes] = {}
        for rid in self.robot_ids:
            if not self.participants[rid].active:
                continue
            frame = self._frame_for(rid, team_due.get(rid, []), gc_due, cognition)
            payload = codec.SENSOR_FRAME.encode(frame)
            self._sensor_pubs[rid].put(payload)
            self._record(self.keys.robot_sensors(*rid), frame)
            sent[rid] = payload
        gc_input = m.GcInput(self.tick, self.sim_time_ms, self.facts, returns_due,
                             list(self._team_messages_sent), self._gc_commands, self._team_message_sizes)
        self._gc_commands = []
        self._team_messages_sent = [0, 0]
        self._team_message_sizes = [[], []]
        payload = codec.GC_INPUT.encode(gc_input)
        self._gc_input_pub.put(payload)
        self._record(self.keys.gc_input, gc_input)
        sent[GC] = payload
        return sent

    def _collect_answers(self, sent: dict[tuple[int, int], bytes], slot_end: float | None) -> None:
        """Wait for the tick's answers: all of them (lockstep) or until the slot ends."""
        lockstep = slot_end is None
        now = time.monotonic()
        deadline = now + self.config.deadline_ms / 1000 if lockstep else slot_end
        resend_at = now + RESEND_INTERVAL_S
        with self._arrived:
            while True:
                missing = [rid for rid, p in self.participants.items()
                           if p.active and self.tick not in p.answers]
                now = time.monotonic()
                if (lockstep and not missing) or now >= deadline:
                    break
                if lockstep and now >= resend_at:
                    for rid in missing:
                        if rid in sent:
                            (self._gc_input_pub if rid == GC else self._sensor_pubs[rid]).put(sent[rid])
                    resend_at = now + RESEND_INTERVAL_S
                self._arrived.wait(min(deadline, resend_at) - now)
            for participant in self.participants.values():
                fresh = participant.answers.pop(self.tick, None)
                participant.answers = {t: a for t, a in participant.answers.items() if t > self.tick}
                participant.lagging_now = participant.active and fresh is None
                if participant.lagging_now:
                    participant.lagging += 1
                if fresh is not None:
                    participant.last_answer = fresh
                    participant.motion_cycles += 1
                participant.fresh = fresh

    def _apply_answers(self) -> None:
        for rid in self.robot_ids:
            participant = self.participants[rid]
            self.physics.set_robot_active(*rid, participant.active)
            answer = participant.last_answer if participant.active else None
            if answer is None:
                continue
            if participant.fresh is not None:
                recorded = answer
                if answer.timings is not None:  # wall-clock figures: a channel of their own, outside the digest
                    self._record(self.keys.robot_timings(*rid), answer.timings, wall_clock=True)
                    recorded = msgspec.structs.replace(answer, timings=None)
                self._record(self.keys.robot_answer(*rid), recorded)
                if answer.beliefs is not None:
                    participant.cognition_cycles += 1
                    with self._lock:
                        self.beliefs[participant.name] = answer.beliefs
                participant.dropped = answer.dropped
                if answer.team_message is not None:
                    self._team_messages_sent[rid[0] - 1] += 1  # an illegal message still uses budget
                    self._team_message_sizes[rid[0] - 1].append(len(answer.team_message))
                    if self._team_message_is_legal(rid, answer.team_message):
                        mates = [r for r in self.robot_ids if r[0] == rid[0] and r != rid
                                 and self.participants[r].active]
                        self.channel.send(rid, mates, self.sim_time_ms, MOTION_TICK_MS, answer.team_message)
                    else:
                        self.channel.record_rejected(rid[0])
                if answer.gc_return is not None:
                    self._return_packets.append(
                        (self.sim_time_ms + MOTION_TICK_MS, m.ReturnPacket(*rid, answer.gc_return)))
            self.physics.command_motion(*rid, answer.motion)
        gc = self.participants[GC]
        if gc.fresh is not None:
            answer = gc.fresh
            gc.dropped = answer.dropped
            self._record(self.keys.gc_answer, answer)
            if answer.control_packet is not None:
                arrival = self.sim_time_ms + max(MOTION_TICK_MS, self.config.gc_delay_ms)
                self._gc_packets.append((arrival, answer.control_packet))
            for request in answer.requests:
                self._apply_placement(request)
            self.gc_summary.add(answer)
            self.facts_tracker.set_plus_x_scoring_team(answer.plus_x_team)
            if answer.game_over and self.stop_reason is None:
                self.stop_reason = "game_over"
            with self._lock:
                self.score, self.game_state = tuple(answer.score), answer.state

    def _team_message_is_legal(self, rid: tuple[int, int], payload: bytes) -> bool:
        """The relay's check: at most 128 bytes, well-formed, and sent as who the sender is."""
        try:
            message = decode_team_message(payload)
        except TeamMessageError as error:
            self._note_rejection(rid, f"malformed team message: {error}")
            return False
        if message.player != rid[1] or message.team != self._gc_team_numbers[rid[0]]:
            self._note_rejection(rid, f"team message claims to be {message.team}.{message.player}")
            self._security_reject("team_message_identity", self.keys.robot_answer(*rid),
                                  f"team message claims to be {message.team}.{message.player}")
            return False
        return True

    def _security_reject(self, kind: str, key: str, reason: str) -> None:
        """Count (summary ``security.rejected``) and log a message sent as someone else."""
        with self._lock:
            count = self.security_rejections[kind] = self.security_rejections.get(kind, 0) + 1
        if str(count).rstrip("0") == "1":  # the 1st, 10th, 100th, ...
            log.warning("security: rejected %s on %s: %s (%d %s so far)", kind, self.keys.relative(key),
                        reason, count, kind)

    def _note_rejection(self, rid: tuple[int, int], reason: str) -> None:
        key = self.keys.robot_answer(*rid)
        self.drops.drop(key + "#team_message", reason)

    def _apply_placement(self, request: m.TeleportRobot | m.PlaceBall) -> None:
        if isinstance(request, m.PlaceBall):
            self.physics.set_ball(request.x_mm, request.y_mm, request.vx_mmps, request.vy_mmps)
            self.facts_tracker.reset()
        elif (request.team, request.player) in self.participants:
            self.physics.set_robot_pose(request.team, request.player, request.pose_field)

    def _step_physics(self) -> None:
        contacts = self.physics.step(MOTION_TICK_MS / 1000)
        self.tick += 1
        ball, velocity = self.physics.ball_position_mm(), self.physics.ball_velocity_mmps()
        truth = self._publish_truth()
        robots, robot_contacts = self.robot_facts.update(truth.robots, contacts.robot_contacts)
        self.facts = msgspec.structs.replace(
            self.facts_tracker.update(ball, velocity, contacts.ball_touches),
            robots=robots, robot_contacts=robot_contacts)

    def _publish_truth(self) -> m.GroundTruth:
        active = {rid: p.active for rid, p in self.participants.items() if rid != GC}
        truth = m.GroundTruth(self.tick, self.sim_time_ms, self.physics.ball_position_mm(),
                              self.physics.ball_velocity_mmps(), self.physics.robot_truths(active))
        with self._lock:
            self.truth = truth
        self._publish(self._truth_pub, self.keys.ground_truth, codec.GROUND_TRUTH, truth)
        return truth

    # ------------------------------------------------------------------ control
    def _unknown_robot(self, request: Any) -> str | None:
        """Why a request for a robot cannot be applied (a robot not in this match), else None."""
        if isinstance(request, m.PlaceScene):
            addressed = request.robots
        elif isinstance(request, ROBOT_REQUEST_TYPES):
            addressed = [request]
        else:
            return None
        unknown = [f"{r.team}.{r.player}" for r in addressed if (r.team, r.player) not in self.robot_ids]
        return f"no robot {', '.join(unknown)} in this match" if unknown else None

    def _apply_controls(self) -> None:
        while True:
            try:
                request, query = self._controls.get_nowait()
            except queue.Empty:
                return
            self._record(self.keys.world_control, request)
            refusal = self._unknown_robot(request)
            if refusal is not None:
                self._reply(query, False, refusal)
                continue
            if isinstance(request, m.Pause):
                self.paused = True
            elif isinstance(request, m.Resume):
                self.paused = False
            elif isinstance(request, m.Step):
                self.steps_left += max(0, request.ticks)
                self._pending_steps.append((query, self.tick + request.ticks))
                continue  # replied once the ticks are done
            elif isinstance(request, (m.SetChannel, m.ChannelChange)):
                change = request if isinstance(request, m.ChannelChange) else \
                    m.ChannelChange(loss=request.loss, delay_ms=request.delay_ms)
                log.info("channel change at %d ms: %s", self.sim_time_ms,
                         self.channel.apply(change, self.sim_time_ms))
            elif isinstance(request, m.StopMatch):
                self.stop_reason = request.reason
            elif isinstance(request, (m.SetGameState, *GC_COMMAND_TYPES)):
                self._gc_commands.append(request)  # relayed inside the next GcInput
            elif isinstance(request, m.PressChestButton):
                self._chest_presses[(request.team, request.player)] += 1
            elif isinstance(request, m.PushRobot):
                self.physics.push_robot(request.team, request.player, request.impulse_x_ns, request.impulse_y_ns)
            elif isinstance(request, m.SetFieldFeatures):
                self._field_features_visible[(request.team, request.player)] = request.visible
            elif isinstance(request, m.MirrorBelief):
                self._mirror_belief.add((request.team, request.player))
            else:  # TeleportRobot, PlaceBall, or a PlaceScene: all of its placements now
                scene = request.robots + [request.ball] if isinstance(request, m.PlaceScene) else [request]
                for placement in scene:
                    if placement is not None:
                        self._apply_placement(placement)
                if self.truth is not None:
                    self._publish_truth()
            self._reply(query, True, "applied")

    def _finish_steps(self) -> None:
        done = [(q, t) for q, t in self._pending_steps if t <= self.tick]
        self._pending_steps = [(q, t) for q, t in self._pending_steps if t > self.tick]
        for query, _target in done:
            self._reply(query, True, "stepped")

    # ------------------------------------------------------------------ main loop
    def request_stop(self, reason: str) -> None:
        """From a signal handler: end the match after the current tick, log closed."""
        self.stop_reason = self.stop_reason or reason

    def run(self) -> int:
        if not self.wait_for_participants():
            self._finish("startup_timeout")
            return EXIT_STARTUP_TIMEOUT
        log.info("all participants joined; match %s starts (%s)", self.config.match_id, self.config.mode)
        self._publish_truth()
        tick_wall_s = MOTION_TICK_MS / 1000 / self.config.speed
        anchor_wall, anchor_tick = time.monotonic(), self.tick
        self._wall_start = anchor_wall
        while self.tick < self.config.total_ticks and self.stop_reason is None:
            self._apply_controls()
            self._apply_joins()
            if self.config.mode == "lockstep" and any(p.awaiting_restart for p in self.participants.values()):
                with self._arrived:  # lockstep: the clock waits for a restarting robot
                    self._arrived.wait(0.05)
                continue
            if self.paused and self.steps_left == 0:
                self._finish_steps()
                with self._arrived:
                    self._arrived.wait(0.05)
                anchor_wall, anchor_tick = time.monotonic(), self.tick
                continue
            slot_end = None
            if self.config.mode == "realtime":
                now = time.monotonic()
                slot_end = anchor_wall + (self.tick + 1 - anchor_tick) * tick_wall_s
                if now - slot_end > REALTIME_MAX_BEHIND_S:
                    anchor_wall, anchor_tick = now, self.tick
                    slot_end = now + tick_wall_s
            self._collect_answers(self._send_inputs(), slot_end)
            self._apply_answers()
            self._step_physics()
            if self.steps_left > 0:
                self.steps_left -= 1
            self._finish_steps()
            if self.tick % STATUS_EVERY_TICKS == 0:
                self._publish(self._teamcomm_pub, self.keys.teamcomm_stats, codec.TEAMCOMM_STATS,
                              m.TeamcommStats(self.sim_time_ms, self.channel.summary()))
                self._publish_status(finished=False, exit_reason="")
        reason = self.stop_reason or "duration_reached"
        self._finish(reason)
        return EXIT_OK

    def _publish_status(self, finished: bool, exit_reason: str) -> m.MatchStatus:
        wall = time.monotonic() - self._wall_start
        lagging = [p.name for p in self.participants.values() if p.lagging_now]
        status = m.MatchStatus(self.sim_time_ms, wall, self.sim_time_ms / 1000 / wall if wall > 0 else 0.0,
                               self.score, self.game_state, lagging, finished, exit_reason)
        self._status_pub.put(codec.MATCH_STATUS.encode(status))
        self._record(self.keys.match_status, status, wall_clock=True)
        if self.recorder is not None:
            self.recorder.flush()
        return status

    def _finish(self, reason: str) -> None:
        status = self._publish_status(finished=True, exit_reason=reason)
        for query, _target in self._pending_steps:
            self._reply(query, False, f"match ended: {reason}")
        self._pending_steps = []
        if self.recorder is not None:
            self.recorder.close()
        if self.config.summary_json:
            self.write_summary(Path(self.config.summary_json), status)
        log.info("match finished: %s, score %s", reason, status.score)

    def summary(self, status: m.MatchStatus) -> dict[str, Any]:
        dropped = {self.keys.relative(k): v for k, v in self.drops.counts().items()}
        for participant in self.participants.values():
            for key, count in participant.dropped.items():
                relative = self.keys.relative(key)
                dropped[relative] = dropped.get(relative, 0) + count
        return {
            "match_id": self.config.match_id,
            "score": list(status.score),
            "sim_seconds": status.sim_time_ms / 1000,
            "wall_seconds": status.wall_seconds,
            "real_time_factor": status.real_time_factor,
            "mode": self.config.mode,
            "seed": self.config.seed,
            "game_state": status.game_state,
            "robots": [
                {"team": p.team, "player": p.player, "motion_cycles": p.motion_cycles,
                 "cognition_cycles": p.cognition_cycles, "lagging": p.lagging,
                 "crashes": p.crashes, "restarts": p.restarts}
                for rid, p in sorted(self.participants.items()) if rid != GC],
            "gc": {**self.gc_summary.to_dict(), "motion_cycles": self.participants[GC].motion_cycles,
                   "lagging": self.participants[GC].lagging},
            "messages": dict(sorted(self.message_counts.items())),
            "dropped": dict(sorted(dropped.items())),
            "teamcomm": self.channel.summary(),
            "security": {"rejected": dict(sorted(self.security_rejections.items()))},
            "exit_reason": status.exit_reason,
        }

    def write_summary(self, path: Path, status: m.MatchStatus) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.summary(status), indent=2) + "\n")
