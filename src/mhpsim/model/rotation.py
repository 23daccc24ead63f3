"""Quaternions (w, x, y, z), body -> world, and small vector helpers.

Products are written out component by component so that every trial's arithmetic
is the same whatever the batch size (no BLAS reductions whose order may change).
"""
from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def matrix(q: np.ndarray) -> np.ndarray:
    """(B, 3, 3) rotation matrices of unit quaternions (B, 4)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


def apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v for (B, 3, 3) and (B, 3)."""
    return R[:, :, 0] * v[:, 0:1] + R[:, :, 1] * v[:, 1:2] + R[:, :, 2] * v[:, 2:3]


def apply_t(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v for (B, 3, 3) and (B, 3)."""
    return R[:, 0, :] * v[:, 0:1] + R[:, 1, :] * v[:, 1:2] + R[:, 2, :] * v[:, 2:3]


def apply_const(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M v for one (3, 3) matrix and (B, 3) vectors."""
    return v[:, 0:1] * M[:, 0] + v[:, 1:2] * M[:, 1] + v[:, 2:3] * M[:, 2]


def multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q of (B, 4) quaternions."""
    pw, px, py, pz = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=1)


def normalise(q: np.ndarray) -> np.ndarray:
    return q / np.sqrt((q * q).sum(axis=1, keepdims=True))


def from_uniforms(u: np.ndarray) -> np.ndarray:
    """Uniform random unit quaternions on SO(3) from (B, 3) uniforms (Shoemake 1992)."""
    u1, u2, u3 = u[:, 0], u[:, 1], u[:, 2]
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    t2, t3 = 2 * np.pi * u2, 2 * np.pi * u3
    q = np.stack([b * np.cos(t3), a * np.sin(t2), a * np.cos(t2), b * np.sin(t3)], axis=1)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)   # canonical sign: w >= 0


def from_heading(theta: np.ndarray) -> np.ndarray:
    """(B, 4) quaternions of rotations by theta (rad) about X3."""
    theta = np.asarray(theta, dtype=float)
    z = np.zeros_like(theta)
    return np.stack([np.cos(theta / 2), z, z, np.sin(theta / 2)], axis=1)


def heading(q: np.ndarray) -> np.ndarray:
    """Rotation angle about X3 of planar quaternions, in (-pi, pi]."""
    h = 2 * np.arctan2(q[:, 3], q[:, 0])
    return np.where(h > np.pi, h - 2 * np.pi, np.where(h <= -np.pi, h + 2 * np.pi, h))
