"""ZMP/IP controller: preview control of the CoM from a reference ZMP, with an observer.

Model (per horizontal axis, x and y alike): the state is (CoM position, CoM speed, ZMP),
the input v is the ZMP rate,

    x(k+1) = A0 x(k) + b0 v(k),   A0 = [[1, dt, 0], [g/zh dt, 1, -g/zh dt], [0, 0, 1]],
    b0 = [0, 0, dt],   measured y = c x = (CoM, ZMP),   c = [[1, 0, 0], [0, 0, 1]].

Controller: the optimal preview servo (Katayama) on the augmented state (sum of the ZMP
error, state increment), cost sum(Qe e^2 + Qx dCoM^2 + R dv^2), gains from the discrete
algebraic Riccati equation (``scipy.linalg.solve_discrete_are``) at start-up:

    v(k) = -Gi sum_{i<=k} (p(i) - p_ref(i)) - Gx x(k) - sum_{j=1..N} Gd(j) p_ref(k+j),

The preview is finite (N frames) while the optimal law sums over an infinite one; the
missing tail of gains multiplies whatever the reference is beyond the preview, which the
plain law takes to be the frame's origin (so its output would depend on where the
walking-engine frame is, and jump when the frame is reset). Here the law is evaluated
relative to a point that follows the preview's last reference with a 1 s time constant:
identical for an infinite preview, independent of the frame, and free of jumps.

Observer (report eq. 2.11): x^(k+1) = A0 x^(k) + L (y(k) - c x^(k)) + b0 v(k), with L the
steady-state Kalman predictor gain for process weights Ql and measurement weights RO,
computed on the measurement scaled by RO^-1/2 (RO spans 13 orders of magnitude: unscaled,
the Riccati solver returns a non-stabilising gain). The innovation is multiplied by the
sensorControlRatio (0 = no sensor feedback, the observer then runs the model alone), and
each measurement row is compared with the estimate of the frame it was measured in
(sensor delay of the ZMP, HAL delay of the joint angles that give the CoM); the
correction goes to the frame after that one and is carried forward through A0 to the
stored estimates since and to the current one, so that the same error is not applied
again on each tick of the delay.

Start-up validation: both the closed-loop controller and the observer must be strictly
stable (spectral radius < 1), otherwise the parameters are rejected naming the file.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from robot_agent.motion_engine.parameters import (
    CONTROLLER_FILE,
    MotionParameterError,
    ZmpControllerParams,
    load_controller,
)

TAIL_TIME_CONSTANT = 1.0  # s, how slowly the assumed reference beyond the preview follows


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview controller and the observer for one parameter set."""

    a0: np.ndarray  # 3x3
    b0: np.ndarray  # 3
    c: np.ndarray  # 2x3
    gi: float  # integral (ZMP error sum) gain
    gx: np.ndarray  # 3, state gain
    gd: np.ndarray  # N, preview gains for p_ref(k+1..k+N)
    l: np.ndarray  # 3x2, observer gain
    controller_radius: float  # spectral radius of the closed-loop augmented system
    observer_radius: float  # spectral radius of A0 - L c


def compute_gains(p: ZmpControllerParams, source: str = "parameters") -> PreviewGains:
    """Controller and observer gains; rejects parameters giving an unstable loop."""
    dt, w2 = p.dt, p.g / p.zh
    a0 = np.array([[1.0, dt, 0.0], [w2 * dt, 1.0, -w2 * dt], [0.0, 0.0, 1.0]])
    b0 = np.array([0.0, 0.0, dt])
    c0 = np.array([[0.0, 0.0, 1.0]])
    # Augmented system (ZMP error sum, state increment), input increment.
    phi = np.zeros((4, 4))
    phi[0, 0] = 1.0
    phi[0, 1:] = (c0 @ a0)[0]
    phi[1:, 1:] = a0
    g = np.zeros((4, 1))
    g[0, 0] = (c0 @ b0)[0]
    g[1:, 0] = b0
    q = np.diag([p.qe, p.qx, 0.0, 0.0])
    r = np.array([[p.r]])
    try:
        pr = scipy.linalg.solve_discrete_are(phi, g, q, r)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise MotionParameterError(f"{source}: ZmpControllerParams: no controller gains "
                                   f"for these R/Qx/Qe ({error})") from None
    s = float(r[0, 0] + (g.T @ pr @ g)[0, 0])
    k = (g.T @ pr @ phi)[0] / s
    gi, gx = float(k[0]), k[1:].copy()
    ac = phi - g @ k[None, :]
    gd = np.empty(p.n)
    gd[0] = -gi
    x = -ac.T @ pr @ np.array([1.0, 0.0, 0.0, 0.0])
    for j in range(1, p.n):
        gd[j] = float(g[:, 0] @ x) / s
        x = ac.T @ x
    controller_radius = float(np.max(np.abs(np.linalg.eigvals(ac))))

    # Observer: Kalman predictor on the whitened measurement.
    c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    scale = np.diag(1.0 / np.sqrt(np.array(p.ro)))
    cs = scale @ c
    try:
        po = scipy.linalg.solve_discrete_are(a0.T, cs.T, np.diag(p.ql), np.eye(2))
    except (np.linalg.LinAlgError, ValueError) as error:
        raise MotionParameterError(f"{source}: ZmpControllerParams: no observer gain for "
                                   f"these Ql/RO ({error})") from None
    l = a0 @ po @ cs.T @ np.linalg.inv(cs @ po @ cs.T + np.eye(2)) @ scale
    observer_radius = float(np.max(np.abs(np.linalg.eigvals(a0 - l @ c))))
    if not (np.all(np.isfinite(gd)) and np.all(np.isfinite(l))) or controller_radius >= 1.0:
        raise MotionParameterError(f"{source}: ZmpControllerParams: the closed-loop "
                                   f"controller is not stable (spectral radius "
                                   f"{controller_radius:.4f}); change R/Qx/Qe")
    if observer_radius >= 1.0:
        raise MotionParameterError(f"{source}: ZmpControllerParams: the observer is not "
                                   f"stable (spectral radius {observer_radius:.4f}); "
                                   f"change Ql/RO")
    return PreviewGains(a0, b0, c, gi, gx, gd, l, controller_radius, observer_radius)


class ZmpIpController:
    """Both horizontal axes of the ZMP/IP controller (columns x, y), SI units.

    Each :meth:`step` advances one frame: it takes the reference ZMP of the coming frames
    ``p_ref(k+1 .. k+N)`` (N x 2) and, optionally, the measured CoM and ZMP of the robot
    (2 x 2: rows CoM, ZMP; columns x, y; NaN where not measured) with the sensor control
    ratio, and returns the new state estimate (3 x 2: CoM, CoM speed, ZMP).
    """

    def __init__(self, params: ZmpControllerParams | None = None,
                 gains: PreviewGains | None = None, source: str | None = None) -> None:
        if params is None:
            params = load_controller()
            source = source or str(CONTROLLER_FILE)
        self.params = params
        self.gains = gains if gains is not None else compute_gains(params,
                                                                   source or "parameters")
        self.preview_length = params.n
        self.state = np.zeros((3, 2))
        self.error_sum = np.zeros(2)
        self.last_ref = np.zeros(2)
        self.last_input = np.zeros(2)
        self.tail = np.zeros(2)
        self._tail_rate = params.dt / TAIL_TIME_CONSTANT
        self._history: deque[np.ndarray] = deque(maxlen=16)
        self._a0_powers = [np.linalg.matrix_power(self.gains.a0, k) for k in range(16)]

    # ----------------------------------------------------------------------- state
    def reset(self, com: np.ndarray | tuple[float, float],
              zmp: np.ndarray | tuple[float, float] | None = None) -> None:
        """Rest at ``com`` (x, y) with the ZMP at ``zmp`` (default: under the CoM)."""
        com = np.asarray(com, dtype=float)
        zmp = com if zmp is None else np.asarray(zmp, dtype=float)
        self.state = np.array([com, [0.0, 0.0], zmp], dtype=float)
        self.error_sum = np.zeros(2)
        self.last_ref = zmp.copy()
        self.last_input = np.zeros(2)
        self.tail = zmp.copy()
        self._history.clear()

    def transform(self, rotation: np.ndarray, translation: np.ndarray) -> None:
        """Express the state in another horizontal frame: p' = rotation p + translation
        (for the walking-engine frame reset when a walk starts)."""
        rot = np.asarray(rotation, dtype=float)
        t = np.asarray(translation, dtype=float)
        s = self.state
        self.state = np.array([rot @ s[0] + t, rot @ s[1], rot @ s[2] + t])
        self.error_sum = rot @ self.error_sum
        self.last_ref = rot @ self.last_ref + t
        self.last_input = rot @ self.last_input
        self.tail = rot @ self.tail + t
        self._history = deque((np.array([rot @ h[0] + t, rot @ h[1], rot @ h[2] + t])
                               for h in self._history), maxlen=self._history.maxlen)

    @property
    def com(self) -> np.ndarray:
        return self.state[0]

    @property
    def zmp(self) -> np.ndarray:
        return self.state[2]

    # ----------------------------------------------------------------------- one frame
    def step(self, preview: np.ndarray, measurement: np.ndarray | None = None,
             ratio: float = 0.0, zmp_delay: int = 0, com_delay: int = 0) -> np.ndarray:
        """Advance one frame. ``preview``: p_ref(k+1 .. k+N), shape (N, 2) (a shorter
        preview is padded with its last row). Returns the new state (3 x 2)."""
        g = self.gains
        n = self.preview_length
        if preview.shape[0] < n:
            pad = np.repeat(preview[-1:], n - preview.shape[0], axis=0)
            preview = np.vstack([preview, pad])
        x = self.state
        self.error_sum += x[2] - self.last_ref
        # The law relative to a slowly following copy of the preview's end (see the
        # module doc): the same as the plain law for an infinite preview; for the
        # truncated one, the reference beyond the preview is taken to stay there.
        self.tail += self._tail_rate * (preview[n - 1] - self.tail)
        origin = self.tail
        relative = x.copy()
        relative[0] -= origin
        relative[2] -= origin
        u = -g.gi * self.error_sum - g.gx @ relative - g.gd @ (preview[:n] - origin)
        new_correction = 0.0
        if measurement is not None and ratio > 0.0:
            x, new_correction = self._correct(measurement, ratio, com_delay, zmp_delay)
        new = g.a0 @ x + new_correction
        new[2] += g.b0[2] * u
        self._history.append(x)
        self.state = new
        self.last_ref = preview[0].copy()
        self.last_input = u
        return new

    def _correct(self, measurement: np.ndarray, ratio: float, com_delay: int,
                 zmp_delay: int) -> tuple[np.ndarray, np.ndarray | float]:
        """The observer's correction for a measurement of the frame ``delay`` ticks ago:
        the innovation against that frame's estimate corrects the frame after it, and is
        carried forward through the model (A0) to the stored estimates since and to the
        current one. So a delayed measurement is not counted again on the next ticks
        (comparing with stale, uncorrected estimates would apply the same error once per
        tick of delay: a loop gain times the delay, which made the walk oscillate).
        Returns the corrected current estimate and the correction of the next one (for
        measurements without delay: the plain observer, L times the innovation)."""
        g = self.gains
        x = self.state.copy()
        new_correction: np.ndarray | float = 0.0
        history = self._history
        for row, state_row, delay in ((0, 0, com_delay), (1, 2, zmp_delay)):
            value = measurement[row]
            if not np.all(np.isfinite(value)):
                continue  # a row without a measurement adds nothing
            delay = min(max(delay, 0), len(history))
            past = x if delay == 0 else history[len(history) - delay]
            correction = ratio * np.outer(g.l[:, row], value - past[state_row])
            if delay == 0:
                new_correction = new_correction + correction
                continue
            # history[-delay] is frame k - delay: frames k - delay + 1 .. k get
            # A0^0, A0^1, .. A0^(delay - 1) times the correction.
            for age in range(delay - 1, 0, -1):
                index = len(history) - age
                history[index] = history[index] + self._a0_powers[delay - 1 - age] @ correction
            x = x + self._a0_powers[delay - 1] @ correction
        return x, new_correction

    def _past(self, delay: int) -> np.ndarray:
        """The estimate of ``delay`` frames before the current one (the current if 0)."""
        if delay <= 0 or not self._history:
            return self.state
        index = max(0, len(self._history) - delay)
        return self._history[index]
