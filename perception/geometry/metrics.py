"""Pose errors and accuracy summaries as small pure functions over numpy arrays (BOP-toolkit style).

Poses are (R, t): R a 3x3 rotation, t a translation in metres; `pts` are (N, 3)
model points in the model frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def transform(pts: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return pts @ np.asarray(R).T + np.asarray(t).reshape(1, 3)


def add(R_est, t_est, R_gt, t_gt, pts: np.ndarray) -> float:
    """Average distance: e_ADD = mean_x || (R_est x + t_est) - (R_gt x + t_gt) ||."""
    return float(
        np.linalg.norm(transform(pts, R_est, t_est) - transform(pts, R_gt, t_gt), axis=1).mean()
    )


def adds(R_est, t_est, R_gt, t_gt, pts: np.ndarray) -> float:
    """Average closest-point distance:

        e_ADD-S = mean_x1 min_x2 || (R_gt x1 + t_gt) - (R_est x2 + t_est) ||.

    Invariant to the object's symmetries; never larger than e_ADD.
    """
    est = transform(pts, R_est, t_est)
    gt = transform(pts, R_gt, t_gt)
    dist, _ = cKDTree(est).query(gt, k=1)
    return float(dist.mean())


def _placed_many(Rs: np.ndarray, ts: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """`pts` under each of H poses: (H, N, 3)."""
    return pts[None] @ np.transpose(Rs, (0, 2, 1)) + np.asarray(ts)[:, None]


def add_many(R_est, t_est, Rs_gt, ts_gt, pts: np.ndarray) -> np.ndarray:
    """`add` of one estimate against each of H poses (H, 3, 3), (H, 3) -> (H,)."""
    diff = _placed_many(Rs_gt, ts_gt, pts) - transform(pts, R_est, t_est)
    return np.linalg.norm(diff, axis=2).mean(axis=1)


def adds_many(R_est, t_est, Rs_gt, ts_gt, pts: np.ndarray) -> np.ndarray:
    """`adds` of one estimate against each of H poses (H, 3, 3), (H, 3) -> (H,): the same
    numbers, the estimate's closest-point tree built once."""
    tree = cKDTree(transform(pts, R_est, t_est))
    gt = _placed_many(Rs_gt, ts_gt, pts)
    dist, _ = tree.query(gt.reshape(-1, 3), k=1)
    return dist.reshape(len(gt), -1).mean(axis=1)


def add_or_adds(R_est, t_est, R_gt, t_gt, pts: np.ndarray, symmetric: bool) -> float:
    """ADD(S): ADD-S for the objects YCB-Video treats as symmetric, ADD for the rest."""
    return (adds if symmetric else add)(R_est, t_est, R_gt, t_gt, pts)


def rotation_error_deg(R_est, R_gt) -> float:
    """e_RE = arccos((tr(R_est R_gt^T) - 1) / 2), in degrees."""
    cos = (np.trace(np.asarray(R_est) @ np.asarray(R_gt).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def rotation_error_up_to_turns_deg(R_est, R_gt, turns: list[np.ndarray]) -> float:
    """The rotation error once the shape's own turns are forgiven:

        e_RE/S = min_{S in {I} + turns} arccos((tr(R_est (R_gt S)^T) - 1) / 2),

    `turns` the 3x3 rotations that map the model's surface onto itself (a box's half turns, a
    can's steps about its axis). What is left is what the shape alone tells; what is
    forgiven only a texture can tell.
    """
    R_gt = np.asarray(R_gt)
    return min(
        [rotation_error_deg(R_est, R_gt)]
        + [rotation_error_deg(R_est, R_gt @ np.asarray(S)) for S in turns]
    )


def translation_error(t_est, t_gt) -> float:
    """e_TE = || t_est - t_gt ||, metres."""
    return float(np.linalg.norm(np.asarray(t_est).ravel() - np.asarray(t_gt).ravel()))


def auc(errors: np.ndarray, max_threshold: float = 0.10) -> float:
    """Area under the accuracy-threshold curve for thresholds 0..max_threshold, in [0, 1], as
    the YCB-Video toolbox (PoseCNN, DenseFusion) computes it: VOCap over the sorted errors.

    With the n errors sorted, d_1 <= ... <= d_n, accuracy a_i = i / n, and only the d_i within
    max_threshold kept (larger, infinite or NaN errors are failures):

        rec = (0, d_1, ..., d_k, max_threshold),  prec = (0, a_1, ..., a_k, a_k),
        prec made non-decreasing, AUC = sum_i (rec_i - rec_{i-1}) prec_i / max_threshold

    over the i where rec changes: on each interval (d_(i-1), d_i] the curve takes the accuracy
    a_i reached at its right end (so a little more than a strict-threshold integral, which
    counts an error only once the threshold passes it).
    """
    e = np.sort(np.nan_to_num(np.asarray(errors, dtype=float), nan=np.inf))
    if e.size == 0:
        return float("nan")
    accuracy = np.arange(1, e.size + 1) / e.size
    within = e <= max_threshold
    rec = np.concatenate([[0.0], e[within], [max_threshold]])
    last = accuracy[within][-1] if within.any() else 0.0
    prec = np.maximum.accumulate(np.concatenate([[0.0], accuracy[within], [last]]))
    i = np.nonzero(rec[1:] != rec[:-1])[0] + 1
    return float(np.sum((rec[i] - rec[i - 1]) * prec[i]) / max_threshold)


def share_below(errors: np.ndarray, threshold: float) -> float:
    errors = np.asarray(errors, dtype=float)
    return float((errors < threshold).mean()) if errors.size else float("nan")
