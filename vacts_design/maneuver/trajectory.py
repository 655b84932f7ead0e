"""The desired task trajectory: rest-to-rest quintic segments and holds (SPEC §6).

Task state (SPEC §6, a point-mass payload): ``x_t = [x_p, φ_1, θ_1, …, φ_m, θ_m, l_1, …,
l_m]`` (m, rad, m); a rigid payload adds its orientation after ``x_p`` as roll, pitch, yaw
(rad, ``R_p = Rz(yaw) Ry(pitch) Rx(roll)``), each interpolated by the same quintic (the
controller turns their rates into the angular velocity, eq. 4).  A segment from ``t_0``
lasting ``T`` moves the coordinates it names from their value at ``t_0`` to its targets
along ``q(τ) = q_0 + (q_1 − q_0)(10τ³ − 15τ⁴ + 6τ⁵)``, ``τ = (t − t_0)/T``: zero velocity
and acceleration at both ends, peak speed ``15/8 · |q_1 − q_0| / T`` at ``τ = ½``.  Between
segments, and in ``hold`` segments, every coordinate stays.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["QUINTIC_PEAK_SPEED", "Trajectory", "quintic"]

_Array = NDArray[np.float64]

#: Peak speed of the rest-to-rest quintic, in units of ``|q_1 − q_0| / T``.
QUINTIC_PEAK_SPEED = 15.0 / 8.0


def quintic(tau: ArrayLike) -> tuple[_Array, _Array, _Array]:
    """``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` and its first two derivatives in τ (τ clipped to [0, 1])."""
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    t2 = t * t
    s = t2 * t * (10.0 + t * (-15.0 + 6.0 * t))
    ds = 30.0 * t2 * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 + t * (-3.0 + 2.0 * t))
    return s, ds, dds


@dataclass(frozen=True)
class Trajectory:
    """Piecewise-quintic task trajectory.

    Parameters
    ----------
    initial : array, shape (k,)
        Task state at t = 0 (SI).
    segments : iterable of (start, duration, targets)
        ``targets`` a sequence of (task index, value); empty for a hold.
    """

    initial: _Array
    pieces: tuple[tuple[float, float, _Array, _Array], ...]

    @classmethod
    def build(
        cls,
        initial: ArrayLike,
        segments: Iterable[tuple[float, float, Iterable[tuple[int, float]]]],
    ) -> Trajectory:
        x = np.array(initial, dtype=float)
        x0 = x.copy()
        pieces = []
        for start, duration, targets in sorted(segments, key=lambda s: s[0]):
            q0 = x.copy()
            for i, v in targets:
                x[i] = v
            if np.any(x != q0):
                pieces.append((float(start), float(duration), q0, x.copy()))
        return cls(x0, tuple(pieces))

    def shifted(self, delta: ArrayLike) -> Trajectory:
        """The trajectory plus a constant ``delta`` (k,) on every coordinate at every time:
        exact for coordinates no segment names (they stay at their initial value)."""
        d = np.asarray(delta, dtype=float)
        pieces = tuple((s, T, q0 + d, q1 + d) for s, T, q0, q1 in self.pieces)
        return Trajectory(self.initial + d, pieces)

    @property
    def size(self) -> int:
        return int(self.initial.shape[0])

    def __call__(self, t: ArrayLike) -> tuple[_Array, _Array, _Array]:
        """Desired ``x_t, ẋ_t, ẍ_t`` at times ``t`` (shape (T,)): three arrays (T, k)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.broadcast_to(self.initial, (t.size, self.size)).copy()
        v = np.zeros_like(x)
        a = np.zeros_like(x)
        for start, duration, q0, q1 in self.pieces:
            after = t >= start
            if not after.any():
                continue
            s, ds, dds = quintic((t[after] - start) / duration)
            dq = q1 - q0
            x[after] = q0 + s[:, None] * dq
            inside = after & (t < start + duration)
            k = inside[after]
            v[inside] = (ds[k, None] / duration) * dq
            a[inside] = (dds[k, None] / duration**2) * dq
        return x, v, a

    def peak_speed(self, index: int) -> float:
        """Largest desired speed of coordinate ``index`` over the maneuver (closed form)."""
        best = 0.0
        for _, duration, q0, q1 in self.pieces:
            best = max(best, QUINTIC_PEAK_SPEED * abs(q1[index] - q0[index]) / duration)
        return best
