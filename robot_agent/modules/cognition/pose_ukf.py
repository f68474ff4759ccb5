"""Unscented Kalman filter of a field pose (x mm, y mm, theta rad), numpy only.

The prediction is batched over hypotheses ((H, 3) means, (H, 3, 3) covariances); an update
takes one hypothesis and every measurement of the frame stacked into one vector. Angles are
wrapped at every step: theta in the sigma residuals, means (weighted circular mean) and state
additions; measurement components with a period (an orientation modulo pi, say) are wrapped
by their period in the residuals and averaged circularly. Merwe's scaled sigma points; the
defaults (alpha 1, beta 2, kappa 0) give non-negative mean weights.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi
STATE_DIM = 3


def wrap(values: np.ndarray, period: float = TWO_PI) -> np.ndarray:
    """``values`` in [-period / 2, period / 2)."""
    return np.mod(values + period / 2.0, period) - period / 2.0


@dataclass(frozen=True)
class SigmaWeights:
    spread: float  # sigma points sit at mean +- spread * columns of sqrt(P)
    mean: np.ndarray  # (7,)
    covariance: np.ndarray  # (7,)

    @classmethod
    def merwe(cls, alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0) -> SigmaWeights:
        n = STATE_DIM
        lam = alpha * alpha * (n + kappa) - n
        rest = 1.0 / (2.0 * (n + lam))
        mean = np.full(2 * n + 1, rest)
        covariance = mean.copy()
        mean[0] = lam / (n + lam)
        covariance[0] = lam / (n + lam) + 1.0 - alpha * alpha + beta
        return cls(spread=math.sqrt(n + lam), mean=mean, covariance=covariance)


def sigma_points(x: np.ndarray, P: np.ndarray, weights: SigmaWeights) -> np.ndarray:
    """(..., 7, 3) sigma points of means (..., 3) and covariances (..., 3, 3)."""
    root = np.linalg.cholesky(P) * weights.spread  # lower: columns are the directions
    columns = np.swapaxes(root, -1, -2)  # (..., 3, 3): row i is column i of the root
    sigmas = np.concatenate([x[..., None, :], x[..., None, :] + columns,
                             x[..., None, :] - columns], axis=-2)
    sigmas[..., 2] = wrap(sigmas[..., 2])
    return sigmas


def state_mean(sigmas: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted mean of states (..., 7, 3); theta as the circular mean."""
    mean = np.einsum("...ij,i->...j", sigmas, w)
    mean[..., 2] = np.arctan2(np.einsum("...i,i->...", np.sin(sigmas[..., 2]), w),
                              np.einsum("...i,i->...", np.cos(sigmas[..., 2]), w))
    return mean


def move(sigmas: np.ndarray, delta_robot: np.ndarray) -> np.ndarray:
    """States moved by the odometry ``delta_robot`` (dx mm, dy mm, dtheta rad, robot frame)."""
    theta = sigmas[..., 2]
    c, s = np.cos(theta), np.sin(theta)
    dx, dy, dtheta = delta_robot
    out = np.empty_like(sigmas)
    out[..., 0] = sigmas[..., 0] + c * dx - s * dy
    out[..., 1] = sigmas[..., 1] + s * dx + c * dy
    out[..., 2] = wrap(theta + dtheta)
    return out


def predict(x: np.ndarray, P: np.ndarray, delta_robot: np.ndarray, Q: np.ndarray,
            weights: SigmaWeights) -> tuple[np.ndarray, np.ndarray]:
    """Every hypothesis (H, 3), (H, 3, 3) moved by the odometry, process noise ``Q`` added."""
    moved = move(sigma_points(x, P, weights), delta_robot)
    mean = state_mean(moved, weights.mean)
    d = moved - mean[..., None, :]
    d[..., 2] = wrap(d[..., 2])
    cov = np.einsum("...ki,k,...kj->...ij", d, weights.covariance, d) + Q
    return mean, _symmetric(cov)


@dataclass(frozen=True)
class UpdateResult:
    x: np.ndarray
    P: np.ndarray
    mahalanobis2: float  # of the innovation, before the update


def update(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, periods: np.ndarray,
           observe: Callable[[np.ndarray], np.ndarray], weights: SigmaWeights) -> UpdateResult:
    """One stacked update of one hypothesis.

    ``observe`` maps sigma points (7, 3) to predicted measurements (7, m); ``periods`` (m,)
    is 0 for plain components and the period of wrapped ones.
    """
    sigmas = sigma_points(x, P, weights)
    Z = observe(sigmas)
    periodic = periods > 0.0
    z_mean = Z.T @ weights.mean
    if periodic.any():
        p = periods[periodic]
        angles = Z[:, periodic] * (TWO_PI / p)
        z_mean[periodic] = np.arctan2(np.sin(angles).T @ weights.mean,
                                      np.cos(angles).T @ weights.mean) * (p / TWO_PI)
    dz = Z - z_mean
    y = z - z_mean
    if periodic.any():
        dz[:, periodic] = wrap(dz[:, periodic], periods[periodic])
        y[periodic] = wrap(y[periodic], periods[periodic])
    dx = sigmas - x
    dx[:, 2] = wrap(dx[:, 2])
    wc = weights.covariance
    S = (dz.T * wc) @ dz + R
    Pxz = (dx.T * wc) @ dz
    S_inv_y = np.linalg.solve(S, y)
    K = np.linalg.solve(S, Pxz.T).T  # S is symmetric
    new_x = x + K @ y
    new_x[2] = float(wrap(new_x[2]))
    new_P = _symmetric(P - K @ S @ K.T)
    return UpdateResult(new_x, new_P, float(y @ S_inv_y))


def _symmetric(P: np.ndarray) -> np.ndarray:
    return (P + np.swapaxes(P, -1, -2)) / 2.0


def repaired(P: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """``P`` made symmetric positive definite (eigenvalues at least ``floor``'s diagonal)."""
    values, vectors = np.linalg.eigh(_symmetric(P))
    return vectors @ np.diag(np.maximum(values, np.min(floor))) @ vectors.T + np.diag(floor)
