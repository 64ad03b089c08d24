"""Rotations about an axis, vectorised over angles: the one piece of kinematics that the IK's forward
check and the sphere cover's product of exponentials share (NumPy only). Angles in radians."""

from __future__ import annotations

import numpy as np


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotations(w: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotations about the unit axis ``w`` by angles ``theta`` (shape (n,)) -> (n, 3, 3) (Rodrigues)."""
    K = _skew(w)
    K2 = K @ K
    s = np.sin(theta)[:, None, None]
    c = np.cos(theta)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * K2
