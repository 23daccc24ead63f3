"""Aggregated control path for box robots with noise-free goal sensors.

On a box, a module's goal sensor i reads ``d_i = [face i external] and [g . n_i > h_i]``
where ``h_i`` is the same for every module on that side of the box.  So every
module's input (c, d) is fixed by its contact pattern and the robot-wide 2N-bit
"front" vector; modules with the same contact pattern ("classes": at most 27 in 3D,
9 in 2D) switch exactly the same pumps.  The path evaluates the truth tables once
per class instead of once per module and sums precomputed per-class pump wrenches.

It gives the same pumps as the per-module reference path (checked exactly by the
tests) and the same wrench up to floating-point summation order (exactly, when all
wrench terms are binary fractions, as for s = 1 cm).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, Robot
from mhpsim.physics.sensing import face_offsets
from mhpsim.engine.sums import lastsum


@dataclass(frozen=True, eq=False)
class BoxClasses:
    """Modules of a box grouped by contact pattern.

    codes     : (K,) int   contact code (bit i = c_{i+1}) of each class
    ext_mask  : (K,) int   bit mask of the class's external (sensing, pumping) faces
    of_module : (N,) int   class of each module
    count     : (K, 2N)    number of external faces i in class k
    wrench    : (K, 2N, 6) summed pump wrench of the external faces i of class k
    offset    : (2N,)      s_i . n_i of every external face i (the box's half-extent)
    """

    codes: np.ndarray
    ext_mask: np.ndarray
    of_module: np.ndarray
    count: np.ndarray
    wrench: np.ndarray
    offset: np.ndarray

    @classmethod
    def build(cls, robot: Robot, per_face: np.ndarray) -> "BoxClasses":
        if not robot.is_box:
            raise ValueError("the aggregated path needs a box robot")
        nf = robot.n_faces
        weights = 1 << np.arange(nf)
        code = (robot.contact.astype(np.int64) * weights).sum(1)
        codes, of_module = np.unique(code, return_inverse=True)
        K = len(codes)
        act = robot.ext_active
        mod, face = robot.ext_module[act], robot.ext_face[act]
        count = np.zeros((K, nf), dtype=np.int64)
        wrench = np.zeros((K, nf, 6))
        np.add.at(count, (of_module[mod], face), 1)
        np.add.at(wrench, (of_module[mod], face), per_face)
        ext_mask = (~codes) & ((1 << nf) - 1)
        # the reference path's own plane offsets (same floats, so identical decisions)
        offsets = face_offsets(robot)
        offset = np.array([offsets[np.nonzero(~robot.contact[:, i])[0][0], i] for i in range(nf)])
        return cls(codes, ext_mask, of_module, count, wrench, offset)

    def front(self, g: np.ndarray) -> np.ndarray:
        """(B,) int: bit i set iff the goal is strictly in front of the box's side i."""
        nf = len(self.offset)
        gn = g[:, FACE_AXIS[:nf]] * FACE_SIGN[:nf]
        bits = gn > self.offset[None]
        return (bits.astype(np.int64) * (1 << np.arange(nf))).sum(1)

    def masks(self, controller, front: np.ndarray):
        """(B, K) pump bit masks per class and (B,) line bit mask, for front codes (B,)."""
        nf = len(self.offset)
        idx = self.codes[None, :] + ((front[:, None] & self.ext_mask[None, :]) << nf)   # (B, K)
        if controller.num_lines:
            lines = np.bitwise_or.reduce(controller.line_table[idx], axis=1)
            idx = idx + (lines.astype(np.int64) << (2 * nf))[:, None]
        else:
            lines = np.zeros(len(front), dtype=np.uint8)
        return controller.pump_table[idx], lines

    def bits(self, masks: np.ndarray) -> np.ndarray:
        """(B, K, 2N) bool pump bits from (B, K) masks."""
        nf = len(self.offset)
        return (masks[:, :, None] >> np.arange(nf, dtype=np.uint8)) & 1 == 1

    def wrench_and_count(self, masks: np.ndarray):
        """(B, 6) pump wrench and (B,) number of active external pumps."""
        b = self.bits(masks)
        B, K, nf = b.shape
        terms = (b[:, :, :, None] * self.wrench[None]).reshape(B, K * nf, 6)
        w = lastsum(np.swapaxes(terms, 1, 2))
        n = (b * self.count[None]).sum(axis=(1, 2))
        return w, n

    def expand(self, robot: Robot, masks: np.ndarray) -> np.ndarray:
        """(B, F_act) per-face pump states, in the reference path's face order."""
        act = robot.ext_active
        mod, face = robot.ext_module[act], robot.ext_face[act].astype(np.uint8)
        return (masks[:, self.of_module[mod]] >> face) & 1 == 1
