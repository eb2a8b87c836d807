"""The report's kinematic controller as pure maths: task function, control function, one step.

r(q) = [p_e - p_d, 1 - x_d.x_e, 1 - y_d.y_e, 1 - z_d.z_e]          (report eq. 1)
f(r): -A when r >= tol, -A r / tol when |r| < tol, +A when r <= -tol (eq. 2)
J_r = [J_v; x_d^T S(x_e) J_w; y_d^T S(y_e) J_w; z_d^T S(z_e) J_w]  (eq. 3)
u = J_r^+(damped) f(r)                                            (eq. 4, as Listing 5 codes it)
"""

from __future__ import annotations

import numpy as np

_EYE6 = np.eye(6)


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def task_residual(pose: np.ndarray, target: np.ndarray) -> np.ndarray:
    residual = np.empty(6)
    residual[:3] = pose[:3, 3] - target[:3, 3]
    residual[3:] = 1.0 - np.einsum("ij,ij->j", target[:3, :3], pose[:3, :3])
    return residual


def task_jacobian(pose: np.ndarray, target: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """Rows x_d^T S(x_e) J_w for the orientation: x_d . (x_e x w) = (x_d x x_e) . w, all three at once."""
    j_r = np.empty((6, jacobian.shape[1]))
    j_r[:3] = jacobian[:3]
    d, e = target[:3, :3], pose[:3, :3]
    # row k is x_d,k x x_e,k, written out: np.cross costs 40 us per call here
    crossed = np.empty((3, 3))
    crossed[:, 0] = d[1] * e[2] - d[2] * e[1]
    crossed[:, 1] = d[2] * e[0] - d[0] * e[2]
    crossed[:, 2] = d[0] * e[1] - d[1] * e[0]
    j_r[3:] = crossed @ jacobian[3:]
    return j_r


def control_function(residual: np.ndarray, gain: float, tolerance: float) -> np.ndarray:
    """Saturating scalar control function applied to each component."""
    return -gain * np.minimum(np.maximum(residual / tolerance, -1.0), 1.0)  # np.clip, at a third of its cost


def damped_pinv(matrix: np.ndarray, damping: float) -> np.ndarray:
    """J^T (J J^T + damping I)^-1."""
    rows = matrix.shape[0]
    return matrix.T @ np.linalg.solve(matrix @ matrix.T + damping * np.eye(rows), np.eye(rows))


def control_step(pose: np.ndarray, target: np.ndarray, jacobian: np.ndarray, gain: float,
                 tolerance: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocity u of the controller and the residual it was computed from."""
    residual = task_residual(pose, target)
    j_r = task_jacobian(pose, target, jacobian)
    # The orientation rows vanish at the solution (1 - cos is flat there), so a fixed damping
    # stalls the iteration short of the pose (the report's ~0.8 deg). Scaling the damping with
    # the residual keeps the report's behaviour far away and lets it converge near the pose.
    scale = min(1.0, float(np.max(np.abs(residual))) / tolerance)
    f = control_function(residual, gain, tolerance)
    # J^T (J J^T + lambda I)^-1 f, solved rather than inverted
    u = j_r.T @ np.linalg.solve(j_r @ j_r.T + (damping * scale) * _EYE6, f)
    return u, residual
