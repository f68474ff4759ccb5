"""The internal serializer: round trips, versioning, and bad payloads as DecodeError only."""

import numpy as np
import pytest

from match_runtime import codec
from match_runtime import messages as m


def sample_frame() -> m.SensorFrame:
    snapshot = m.SceneSnapshot(m.Pose2D(1.0, 2.0, 3.0), 0.1, m.Vec3(4.0, 5.0, 50.0),
                               [m.SceneRobot(2, 1, m.Pose2D(0.0, 0.0, -3.1), False)])
    delivery = m.TeamMessageDelivery(1, 2, 100, 130, b"\x01\x02")
    return m.SensorFrame(7, 70, False, False, [delivery], [b"RGme"], snapshot)


def test_round_trip_keeps_every_field():
    frame = sample_frame()
    assert codec.SENSOR_FRAME.decode(codec.SENSOR_FRAME.encode(frame)) == frame


def test_control_requests_are_a_tagged_union():
    for request in (m.TeleportRobot(1, 2, m.Pose2D(0, 0, 0)), m.PlaceBall(1.0, 2.0), m.Pause(), m.Step(5),
                    m.SetGameState("playing"), m.ParticipantDown(1, 1, "x", True)):
        assert codec.CONTROL_REQUEST.decode(codec.CONTROL_REQUEST.encode(request)) == request


def test_wrong_version_and_wrong_schema_are_rejected():
    payload = bytearray(codec.SENSOR_FRAME.encode(sample_frame()))
    payload[1] += 1
    with pytest.raises(codec.DecodeError, match="version"):
        codec.SENSOR_FRAME.decode(bytes(payload))
    with pytest.raises(codec.DecodeError, match="schema"):
        codec.ROBOT_ANSWER.decode(codec.SENSOR_FRAME.encode(sample_frame()))


def test_schema_ids_are_unique():
    ids = [c.schema_id for c in codec.ALL_CODECS]
    assert len(ids) == len(set(ids))


@pytest.mark.parametrize("target", codec.ALL_CODECS, ids=lambda c: c.name)
def test_random_and_truncated_payloads_raise_decode_error_only(target):
    rng = np.random.default_rng(5)
    valid = codec.SENSOR_FRAME.encode(sample_frame())
    for _ in range(1000):
        if rng.random() < 0.5:
            payload = rng.bytes(int(rng.integers(0, 200)))
        else:  # a valid header and a mangled or cut body
            cut = valid[: int(rng.integers(0, len(valid)))]
            payload = bytes((target.schema_id, target.version)) + cut[2:]
        try:
            target.decode(payload)
        except codec.DecodeError:
            pass


def test_drop_counter_counts_per_key():
    drops = codec.DropCounter()
    for _ in range(3):
        drops.drop("a", "bad")
    drops.drop("b", "bad")
    assert drops.counts() == {"a": 3, "b": 1}
    assert drops.total() == 4
