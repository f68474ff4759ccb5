"""ZMP/IP preview controller and observer: gains from the Riccati equation, tracking of a
reference ZMP step, observer convergence with perfect sensors, delays, frame changes and
strict parameter files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine.zmp_controller import ZmpIpController, compute_gains

PARAMS = mp.load_controller()
N = PARAMS.n


def _step_reference(ticks: int, at: int, size: tuple[float, float]) -> np.ndarray:
    ref = np.zeros((ticks + N + 1, 2))
    ref[at:] = size
    return ref


def _run(controller: ZmpIpController, ref: np.ndarray, ticks: int) -> np.ndarray:
    """Tick k: the preview p_ref(k .. k+N-1); returns the states (ticks x 3 x 2)."""
    out = []
    for k in range(ticks):
        out.append(controller.step(ref[k:k + N]).copy())
    return np.array(out)


def test_gains_come_from_the_riccati_equation_and_give_a_stable_loop():
    gains = compute_gains(PARAMS)
    assert gains.controller_radius < 1.0 and gains.observer_radius < 1.0
    assert gains.gd.shape == (N,) and np.all(np.isfinite(gains.gd))
    # The preview gains fade with the look-ahead: beyond 1 s they are negligible.
    assert abs(gains.gd[-1]) < 0.01 * np.max(np.abs(gains.gd))
    # A0 / b0 as in the report (g / zh dt in the CoM speed row).
    w2dt = PARAMS.g / PARAMS.zh * PARAMS.dt
    assert gains.a0 == pytest.approx(np.array([[1, 0.01, 0], [w2dt, 1, -w2dt], [0, 0, 1]]))
    assert gains.b0 == pytest.approx([0.0, 0.0, 0.01])


def test_com_tracks_a_step_in_the_reference_zmp_and_moves_before_it():
    controller = ZmpIpController(PARAMS)
    controller.reset((0.0, 0.0))
    ticks, at, size = 500, 200, (0.05, -0.03)
    ref = _step_reference(ticks, at, size)
    states = _run(controller, ref, ticks)
    com, zmp = states[:, 0, :], states[:, 2, :]
    # The ZMP follows the reference (within 1 mm) ...
    assert np.max(np.abs(zmp - ref[:ticks])) < 1e-3
    # ... the CoM ends on the new ZMP, without overshoot ...
    assert com[-1] == pytest.approx(size, abs=1e-4)
    assert np.max(com[:, 0]) < size[0] + 1e-3 and np.min(com[:, 1]) > size[1] - 1e-3
    # ... and starts moving before the ZMP does (the reason for the preview).
    assert com[at - 10, 0] > 0.005 and com[at - 10, 1] < -0.003
    assert np.all(np.abs(zmp[:at - 1]) < 1e-3)


def test_zmp_follows_a_walking_like_reference():
    controller = ZmpIpController(PARAMS)
    controller.reset((0.0, 0.0))
    t = np.arange(1200) * 0.01
    ref = np.stack([0.25 * t, 0.04 * np.sign(np.sin(np.pi * t / 0.2))], axis=1)
    ref[:100] = 0.0
    states = _run(controller, ref, 1000)
    error = np.abs(states[:, 2, :] - ref[:1000])
    assert np.sqrt(np.mean(error ** 2)) < 2e-3
    # The CoM sways less than the ZMP and progresses with it.
    assert np.max(np.abs(states[200:, 0, 1])) < 0.04
    assert states[-1, 0, 0] == pytest.approx(ref[999, 0], abs=0.02)


def _plant_run(ratio: float, delay: int = 0, ticks: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """The controller on its estimate drives a 'real' LIPM that starts elsewhere; perfect
    sensors measure the real CoM and ZMP (``delay`` ticks old). Returns the estimation
    errors and the real states."""
    controller = ZmpIpController(PARAMS)
    controller.reset((0.0, 0.0))
    gains = controller.gains
    real = np.array([[0.01, -0.008], [0.02, 0.0], [0.0, 0.004]])  # CoM, speed, ZMP
    history = [real.copy()]
    ref = np.zeros((N, 2))
    errors, reals = [], []
    for _ in range(ticks):
        measured = history[max(0, len(history) - 1 - delay)]
        controller.step(ref, np.array([measured[0], measured[2]]), ratio,
                        zmp_delay=delay, com_delay=delay)
        u = controller.last_input  # the input it applied
        real = gains.a0 @ real + np.outer(gains.b0, u)
        history.append(real.copy())
        errors.append(np.max(np.abs(real - controller.state)))
        reals.append(real.copy())
    return np.array(errors), np.array(reals)


def test_with_perfect_sensors_the_observer_converges():
    errors, reals = _plant_run(ratio=1.0)
    assert errors[0] > 1e-3
    assert errors[-1] < 1e-6
    assert np.max(np.abs(reals[-1])) < 1e-4  # and the real robot comes to rest


def test_with_delayed_perfect_sensors_the_observer_still_converges():
    errors, _ = _plant_run(ratio=1.0, delay=3, ticks=600)
    assert errors[-1] < 1e-5


def test_without_sensor_feedback_a_real_offset_is_never_corrected():
    errors, reals = _plant_run(ratio=0.0, ticks=150)
    # The LIPM is unstable: the real robot runs away from the controller's estimate.
    assert errors[-1] > 10 * errors[0]


def test_a_missing_measurement_row_adds_nothing():
    a, b = ZmpIpController(PARAMS), ZmpIpController(PARAMS)
    ref = np.zeros((N, 2))
    for _ in range(20):
        sa = a.step(ref, np.array([[np.nan, np.nan], [0.01, 0.0]]), 1.0)
        # The same as measuring exactly the estimated CoM.
        sb = b.step(ref, np.array([b.state[0].copy(), [0.01, 0.0]]), 1.0)
    assert np.all(np.isfinite(sa))
    assert not np.allclose(sa, 0.0)  # the ZMP row was used
    assert sa == pytest.approx(sb, abs=1e-12)


def test_sensor_control_ratio_zero_ignores_the_measurement():
    a, b = ZmpIpController(PARAMS), ZmpIpController(PARAMS)
    ref = np.zeros((N, 2))
    for _ in range(50):
        sa = a.step(ref, np.array([[0.05, 0.05], [0.05, 0.05]]), 0.0)
        sb = b.step(ref)
    assert sa == pytest.approx(sb)


def test_changing_the_frame_changes_nothing_but_the_coordinates():
    a, b = ZmpIpController(PARAMS), ZmpIpController(PARAMS)
    ref = _step_reference(300, 50, (0.04, 0.02))
    _run(a, ref, 120)
    _run(b, ref, 120)
    angle = 0.7
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    shift = np.array([1.0, -2.0])
    b.transform(rot, shift)
    for k in range(120, 200):
        sa = a.step(ref[k:k + N])
        sb = b.step(ref[k:k + N] @ rot.T + shift)
    assert sb[0] == pytest.approx(rot @ sa[0] + shift, abs=1e-9)
    assert sb[1] == pytest.approx(rot @ sa[1], abs=1e-9)


def test_a_short_preview_is_padded_with_its_last_value():
    a, b = ZmpIpController(PARAMS), ZmpIpController(PARAMS)
    ref = np.full((N, 2), 0.02)
    assert a.step(ref[:10]) == pytest.approx(b.step(ref))


@pytest.mark.parametrize("change, message", [
    ({"Qy": 1.0}, "unknown field `Qy`"),
    ({"N": 5}, "`N` must be"),
    ({"RO": [1e17]}, "RO"),
    ({"zh": "high"}, "zh"),
    ({"dt": 0.02}, "`dt` must be"),
    ({"R": 0.0}, "`R` must be"),
])
def test_parameter_file_is_strict_and_errors_name_file_and_key(tmp_path, change, message):
    data = json.loads(mp.CONTROLLER_FILE.read_text())
    data.update(change)
    path = tmp_path / "zmp_ip_controller.json"
    path.write_text(json.dumps(data))
    with pytest.raises(mp.MotionParameterError) as error:
        mp.load_controller(path)
    assert str(path) in str(error.value) and message in str(error.value)


def test_parameter_file_without_a_key_is_rejected(tmp_path):
    data = json.loads(mp.CONTROLLER_FILE.read_text())
    del data["Qe"]
    path = tmp_path / "c.json"
    path.write_text(json.dumps(data))
    with pytest.raises(mp.MotionParameterError, match="missing required field `Qe`"):
        mp.load_controller(path)


def test_the_default_file_has_the_published_constants():
    p = mp.load_controller()
    assert (p.zh, p.dt, p.r, p.qx, p.qe) == (0.268, 0.01, 1e-10, 0.8, 0.4)
    assert 50 <= p.n <= 100 and p.ql == (1.0, 1.0, 100.0) and p.ro == (1e17, 1e4)


def test_a_delayed_measurement_is_carried_forward_and_not_counted_twice():
    """The innovation against the estimate of ``delay`` frames ago corrects the frames
    since: the current estimate moves by A0^delay L e (not by L e, as if it were new)."""
    delay = 3
    a, b = ZmpIpController(PARAMS), ZmpIpController(PARAMS)
    ref = np.zeros((N, 2))
    for _ in range(delay + 2):
        a.step(ref)
        b.step(ref)
    past = a._past(delay).copy()
    offset = np.array([0.01, 0.0])
    measurement = np.array([past[0] + offset, [np.nan, np.nan]])
    a.step(ref, measurement, 1.0, com_delay=delay)
    b.step(ref)
    l_e = np.outer(a.gains.l[:, 0], offset)
    expected = np.linalg.matrix_power(a.gains.a0, delay) @ l_e
    assert a.state - b.state == pytest.approx(expected, abs=1e-12)
