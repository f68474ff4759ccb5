"""Frame handling that belongs to the hardware layer because it touches the snapshot."""

from __future__ import annotations

from match_runtime.messages import SensorFrame


def merge_skipped_frames(frames: list[SensorFrame]) -> SensorFrame:
    """A robot that fell behind runs only the newest frame but keeps every packet it got.

    The newest snapshot of the batch is kept (rendering an older one would show the robot
    a world it is no longer in); the result is a cognition frame if any of them was.
    """
    newest = frames[-1]
    if len(frames) == 1:
        return newest
    team_messages = [d for frame in frames for d in frame.team_messages]
    gc_packets = [p for frame in frames for p in frame.gc_packets]
    snapshot = next((f.snapshot for f in reversed(frames) if f.snapshot is not None), None)
    cognition = any(frame.cognition for frame in frames)
    return SensorFrame(newest.tick, newest.sim_time_ms, cognition, newest.fallen,
                       team_messages, gc_packets, snapshot)
