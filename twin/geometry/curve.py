"""Curves on a part: the section curves a laser stripe draws and the spine along the sweep.

A curve is parametrised on t in [0, 1]. Concrete curves give points, tangents' derivatives and
surface normals; arc length and curvature follow from those here, once, for every kind of curve.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.interpolate import CubicHermiteSpline

_ARC_TABLE = 4097


class Curve(ABC):
    """A curve C(t), t in [0, 1], lying on a surface."""

    @abstractmethod
    def points(self, t: np.ndarray) -> np.ndarray:
        """t : (n,) float -> (n, 3) float, points on the curve, m."""

    @abstractmethod
    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """t : (n,) float -> (C'(t), C''(t)), each (n, 3) float."""

    @abstractmethod
    def normals(self, t: np.ndarray) -> np.ndarray:
        """t : (n,) float -> (n, 3) float, unit surface normals towards the scanner side."""

    def curvature(self, t: np.ndarray) -> np.ndarray:
        """Curvature |C' x C''| / |C'|^3 (docs/methods.md §3, eq. 8), 1/m. t : (n,) -> (n,)."""
        d1, d2 = self.derivatives(np.asarray(t, dtype=float))
        speed = np.linalg.norm(d1, axis=1)
        return np.linalg.norm(np.cross(d1, d2), axis=1) / np.maximum(speed, 1e-300) ** 3

    @cached_property
    def _arc_table(self) -> tuple[CubicHermiteSpline, CubicHermiteSpline]:
        from scipy.interpolate import CubicHermiteSpline  # here: simulating needs no curves

        # s(t) on a fine grid by the end-corrected trapezoid rule (O(h^4)), interpolated by cubic
        # Hermite splines that use the exact speed as slope, both ways: t -> s and s -> t are
        # then exact to ~1e-12 relative for smooth curves, and monotone.
        t = np.linspace(0.0, 1.0, _ARC_TABLE)
        d1, d2 = self.derivatives(t)
        speed = np.maximum(np.linalg.norm(d1, axis=1), 1e-300)
        dspeed = np.einsum("ij,ij->i", d1, d2) / speed
        h = np.diff(t)
        steps = 0.5 * h * (speed[1:] + speed[:-1]) + h**2 / 12 * (dspeed[:-1] - dspeed[1:])
        s = np.concatenate([[0.0], np.cumsum(np.maximum(steps, 0.0))])
        s = np.maximum.accumulate(s)
        keep = np.concatenate([[True], np.diff(s) > 0])
        return (CubicHermiteSpline(t, s, speed),
                CubicHermiteSpline(s[keep], t[keep], 1.0 / speed[keep]))

    @property
    def length(self) -> float:
        """Arc length, m."""
        return float(self._arc_table[0](1.0))

    def arc_length(self, t: np.ndarray) -> np.ndarray:
        """t : (n,) -> (n,) arc length from t = 0, m."""
        return self._arc_table[0](np.clip(t, 0.0, 1.0))

    def param_at_arc(self, s: np.ndarray) -> np.ndarray:
        """s : (n,) arc length from t = 0, m -> (n,) parameters in [0, 1]."""
        return np.clip(self._arc_table[1](np.clip(s, 0.0, self.length)), 0.0, 1.0)


class SubCurve(Curve):
    """The stretch t in [t0, t1] of `curve`, on its own t in [0, 1]."""

    def __init__(self, curve: Curve, t0: float, t1: float) -> None:
        self.curve, self.t0, self.t1 = curve, float(t0), float(t1)

    def _t(self, t: np.ndarray) -> np.ndarray:
        return self.t0 + (self.t1 - self.t0) * np.asarray(t, dtype=float)

    def points(self, t: np.ndarray) -> np.ndarray:
        return self.curve.points(self._t(t))

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d1, d2 = self.curve.derivatives(self._t(t))
        k = self.t1 - self.t0
        return d1 * k, d2 * (k * k)

    def normals(self, t: np.ndarray) -> np.ndarray:
        return self.curve.normals(self._t(t))
