"""Minimal road surfaces shared by tests and the plant checks.

The full road (elevation and roughness from a track) lives in :mod:`lmp2drake.road`; any
object with ``height_and_normal(x, y) -> (h, nx, ny, nz)`` (world frame, metres, unit
normal) can drive the car force system.
"""
from __future__ import annotations


class FlatRoad:
    """A horizontal plane at height ``z0_m`` in the world frame."""

    def __init__(self, z0_m: float = 0.0):
        self.z0_m = float(z0_m)

    def height_and_normal(self, x: float, y: float) -> tuple[float, float, float, float]:
        return self.z0_m, 0.0, 0.0, 1.0
