"""The safety layer's correction: the least-norm change of an action that satisfies linear constraints.

For an action a in R^2 and constraints G x <= b (the linearised separations plus the action box
|x_d| <= 1), we want

    x* = argmin_x 1/2 ||x - a||^2   s.t.   G x <= b                           (thesis Sec. 3.3)

With one active constraint this is the thesis's closed form x* = a - lambda* g,
lambda* = (g^T a - b) / g^T g (Algorithm 1 lines 23-24). With several it is a small QP, solved here
exactly by enumerating active sets: x* - a is a non-negative combination of the active constraints'
normals, and in 2D some subset of at most two linearly independent ones suffices, so x* is one of
a itself, the projection of a onto one constraint line, or the intersection point of two constraint
lines. The candidate that is feasible and closest to a is x*. This costs at most 1 + K + K(K - 1)/2
candidates for K constraints (K <= 10 here) and is vectorised over the batch.

When no candidate is feasible the constraints contradict each other inside the action box; then the
soft problem  min ||x - a||^2 + rho sum_k max(0, g_k^T x - b_k)^2  over the box (slack penalty rho)
is solved by accelerated projected gradient, and the step is counted as infeasible.
"""

from typing import NamedTuple

import numpy as np

FEASIBILITY_TOLERANCE = 1e-6


class Projection(NamedTuple):
    actions: np.ndarray  # (M, 2) corrected
    changed: np.ndarray  # (M,) bool, the correction moved the action
    infeasible: np.ndarray  # (M,) bool, the soft fallback was used


def with_action_box(
    normals: np.ndarray, bounds: np.ndarray, limit: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Append the box constraints |x_d| <= limit to (M, K, D) normals and (M, K) bounds."""
    m, _, d = normals.shape
    box = np.concatenate([np.eye(d), -np.eye(d)])
    return (
        np.concatenate([normals, np.broadcast_to(box, (m, 2 * d, d))], axis=1),
        np.concatenate([bounds, np.full((m, 2 * d), limit)], axis=1),
    )


def _candidates(actions: np.ndarray, normals: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Every active-set candidate (M, C, 2): a, its projections on each line, each pair's intersection."""
    norm_sq = np.einsum("mkd,mkd->mk", normals, normals)
    excess = np.einsum("mkd,md->mk", normals, actions) - bounds
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        singles = actions[:, None, :] - (excess / norm_sq)[..., None] * normals
    k = normals.shape[1]
    first, second = np.triu_indices(k, 1)
    g1, g2 = normals[:, first], normals[:, second]  # (M, P, 2)
    b1, b2 = bounds[:, first], bounds[:, second]
    det = g1[..., 0] * g2[..., 1] - g1[..., 1] * g2[..., 0]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = (b1 * g2[..., 1] - b2 * g1[..., 1]) / det
        y = (g1[..., 0] * b2 - g2[..., 0] * b1) / det
    pairs = np.stack([x, y], axis=-1)
    pairs[np.abs(det) < 1e-12] = np.nan
    return np.concatenate([actions[:, None, :], singles, pairs], axis=1)


def _soft_solution(
    actions: np.ndarray, normals: np.ndarray, bounds: np.ndarray, slack_penalty: float, iterations: int = 300
) -> np.ndarray:
    """min ||x - a||^2 + rho ||max(0, G x - b)||^2 over the box, by FISTA (Beck and Teboulle 2009)."""
    lipschitz = 2.0 * (1.0 + slack_penalty * np.einsum("mkd,mkd->m", normals, normals))
    step = (1.0 / lipschitz)[:, None]
    x = np.clip(actions, -1.0, 1.0)
    y, t = x.copy(), 1.0
    for _ in range(iterations):
        violation = np.maximum(0.0, np.einsum("mkd,md->mk", normals, y) - bounds)
        grad = 2.0 * (y - actions) + 2.0 * slack_penalty * np.einsum("mk,mkd->md", violation, normals)
        x_next = np.clip(y - step * grad, -1.0, 1.0)
        t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
        y = x_next + ((t - 1.0) / t_next) * (x_next - x)
        x, t = x_next, t_next
    return x


def least_norm_correction(
    actions: np.ndarray, normals: np.ndarray, bounds: np.ndarray, slack_penalty: float
) -> Projection:
    """Solve the correction for M problems: actions (M, 2), constraint normals (M, K, 2), bounds (M, K).

    The constraints are ``normals[m, k] @ x <= bounds[m, k]``; the action box |x_d| <= 1 is added here.
    """
    actions = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
    safety_normals = np.asarray(normals, dtype=np.float64)
    safety_bounds = np.asarray(bounds, dtype=np.float64)
    all_normals, all_bounds = with_action_box(safety_normals, safety_bounds)
    candidates = _candidates(actions, all_normals, all_bounds)  # (M, C, 2)
    slack = np.einsum("mkd,mcd->mck", all_normals, candidates) - all_bounds[:, None, :]
    feasible = np.all(slack <= FEASIBILITY_TOLERANCE, axis=2) & np.all(np.isfinite(candidates), axis=2)
    distance = np.where(feasible, np.sum((candidates - actions[:, None, :]) ** 2, axis=2), np.inf)
    best = np.argmin(distance, axis=1)
    corrected = candidates[np.arange(len(actions)), best]
    infeasible = ~np.any(feasible, axis=1)
    if np.any(infeasible):
        corrected[infeasible] = _soft_solution(
            actions[infeasible], safety_normals[infeasible], safety_bounds[infeasible], slack_penalty
        )
    changed = np.any(np.abs(corrected - actions) > 1e-9, axis=1)
    return Projection(corrected, changed, infeasible)
