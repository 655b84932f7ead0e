"""The formation in its environment (SPEC §5): where the multirotors are, how much room the
system takes, and whether a design fits.

Loop closure (eq. 1): cable i ends at ``e_i = a_i + l_i R_p u_i``, ``a_i`` its attachment
point in the world frame (the payload position ``p`` of ``environment.payload_position`` for
a point mass, ``p + R_p B_i`` for a rigid body).  Multirotor j's frame is placed **level**
(no tilt; heading ψ_j from its ``yaw`` policy, ``optimal`` included) so that its cable exit
point ``x_I`` sits at the cable's end::

    o_j = e_i - R_z(ψ_j) x_I

``x_I`` is the centre of mass ``x_G`` for the ACTS, the guide point of a ``guide`` exit, and
for a ``drum`` exit the tangential exit of eq. 19 for the cable direction in the level frame,
``R_z(ψ_j)ᵀ R_p u_i`` (:func:`vacts_design.model.winch.drum_exit`).  A multirotor carrying two
cables cannot in general put both exit points on their cable ends: its frame is placed at
the mean of the two placements.  Its sphere (``radius``) is centred on ``o_j``.

Metrics (batched, shape (B,), lengths in m):

``width_x``, ``width_y``, ``height``
    Extent along the world x, y and z axes of the union of the spheres and the payload point.
``clearance_min``
    The smallest gap ``‖o_j - o_k‖ - r_j - r_k`` between two spheres (negative: they
    overlap, a collision); ``+inf`` with one multirotor.
``environment_margin``
    The smallest signed distance from a sphere or the payload point to a wall
    (``environment.bounds``; negative: outside); ``+inf`` without walls.
``fits``
    Every gap ≥ ``clearance``, every sphere and the payload inside the bounds, every VACTS
    cable length within its winch's ``length_range``.  ``fit_violation`` (m) is the largest
    amount by which one of these fails (0 when the design fits): the constraint an optimiser
    drives to zero.

A design that does not fit carries the first rule it breaks, in this order: two spheres
overlap, two spheres closer than the clearance, a multirotor outside a wall, the payload
outside a wall, a cable longer or shorter than its winch holds (:data:`EXCLUSIONS`).
Everything is elementwise arithmetic over the design axis, so a design gives the same bits
alone or in any batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..base.coded import Coded
from .system import SystemBatch
from .winch import drum_exit

__all__ = ["EXCLUSIONS", "GEOMETRY_METRICS", "FormationResult", "formation_geometry"]

#: Why a design does not fit, by kind; ``{a}``/``{b}`` are 1-based multirotor or cable numbers,
#: ``{ax}`` a world axis.
EXCLUSIONS = (
    "",
    "excluded: multirotors {a} and {b} collide",
    "excluded: multirotors {a} and {b} closer than the clearance",
    "excluded: multirotor {a} outside the {ax} bounds",
    "excluded: the payload outside the {ax} bounds",
    "excluded: cable {a} longer than its winch holds",
    "excluded: cable {a} shorter than its winch allows",
)
_AXES = "xyz"

#: The metrics of the ``geometry`` group, in column order (results columns add ``_m`` to the
#: lengths: ``width_y_m``; ``fits`` is boolean).
GEOMETRY_METRICS = ("width_x", "width_y", "height", "clearance_min", "environment_margin", "fits")


@dataclass(frozen=True)
class FormationResult:
    """Positions and room of B designs (see the module docstring).

    Attributes
    ----------
    cable_end : ndarray, shape (B, m, 3)
        ``e_i``, world frame, m.
    centre : ndarray, shape (B, n, 3)
        Frame origin of each multirotor (the centre of its sphere), world frame, m.
    radius : ndarray, shape (B, n)
    payload : ndarray, shape (B, 3)
    width_x, width_y, height, clearance_min, environment_margin, fit_violation : ndarray (B,)
    fits : ndarray of bool, shape (B,)
    exclusion : Coded
        Why each design does not fit (label ``''`` when it fits; :data:`EXCLUSIONS`).
    """

    cable_end: NDArray[np.float64]
    centre: NDArray[np.float64]
    radius: NDArray[np.float64]
    payload: NDArray[np.float64]
    width_x: NDArray[np.float64]
    width_y: NDArray[np.float64]
    height: NDArray[np.float64]
    clearance_min: NDArray[np.float64]
    environment_margin: NDArray[np.float64]
    fit_violation: NDArray[np.float64]
    fits: NDArray[np.bool_]
    exclusion: Coded

    def metric(self, name: str) -> NDArray:
        """One of :data:`GEOMETRY_METRICS` (or ``fit_violation``) by name."""
        if name not in (*GEOMETRY_METRICS, "fit_violation"):
            raise KeyError(name)
        return getattr(self, name)


def _rotate_z(c: NDArray, s: NDArray, v: NDArray) -> NDArray:
    """``R_z(ψ) v`` for ``c = cos ψ``, ``s = sin ψ`` (elementwise, any leading shape)."""
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], -1)


def _exit_point(sysb: SystemBatch, j: int, k: int, u_world: NDArray, c, s) -> NDArray:
    """Exit point ``x_I`` (body frame, (B, 3)) of the k-th cable of multirotor j, its frame
    level with heading ψ (``c``, ``s``)."""
    ex = sysb.multirotors[j].exits[k]
    B = sysb.size
    if ex.kind != "drum":
        return np.broadcast_to(ex.point, (B, 3))
    # R_z(ψ)ᵀ u: the cable in the level body frame
    u_body = np.stack(
        [
            c * u_world[:, 0] + s * u_world[:, 1],
            -s * u_world[:, 0] + c * u_world[:, 1],
            u_world[:, 2],
        ],
        -1,
    )
    x_I, _ = drum_exit(u_body, ex.offset, ex.R_w, ex.drum_radius, ex.exit_offset, ex.wind)
    return x_I


def formation_geometry(sysb: SystemBatch, u_payload: NDArray, heading: NDArray) -> FormationResult:
    """The formation of every design of a batch and its metrics (SPEC §5, eq. 1).

    Parameters
    ----------
    sysb : SystemBatch
    u_payload : ndarray, shape (B, m, 3)
        Cable directions in the payload frame (payload → multirotor).
    heading : ndarray, shape (B, n)
        Heading ψ_j of each multirotor (rad), as the tension space used it.
    """
    B, m, n = sysb.size, sysb.n_cables, sysb.n_multirotors
    assert sysb.payload_position is not None and sysb.bounds is not None
    assert sysb.radius is not None and sysb.length_range is not None
    assert sysb.clearance is not None
    p = np.broadcast_to(sysb.payload_position, (B, 3))
    R = np.broadcast_to(sysb.payload_rotation, (B, 3, 3))
    identity = bool(np.all(R == np.eye(3)))

    def rot_p(v: NDArray) -> NDArray:  # R_p v, (B, k, 3), written out
        if identity:
            return v
        rows = [
            R[:, None, r, 0] * v[..., 0]
            + R[:, None, r, 1] * v[..., 1]
            + R[:, None, r, 2] * v[..., 2]
            for r in range(3)
        ]
        return np.stack(rows, -1)

    u_world = rot_p(u_payload)
    if sysb.dim == 6:
        att = sysb.attachments[:, list(sysb.cable_attachment)]  # (B, m, 3), payload frame
        anchor = p[:, None, :] + rot_p(att)
    else:
        anchor = np.broadcast_to(p[:, None, :], (B, m, 3))
    length = np.broadcast_to(sysb.length, (B, m))
    end = anchor + length[..., None] * u_world  # eq. 1

    centre = np.empty((B, n, 3))
    for j in range(n):
        c, s = np.cos(heading[:, j]), np.sin(heading[:, j])
        mine = sysb.cables_of(j)
        acc = np.zeros((B, 3))
        for k, i in enumerate(mine):
            x_I = _exit_point(sysb, j, k, u_world[:, i], c, s)
            acc = acc + (end[:, i] - _rotate_z(c, s, x_I))
        centre[:, j] = acc if len(mine) == 1 else acc / len(mine)
    r = np.broadcast_to(sysb.radius, (B, n))

    # extents of the spheres and the payload point
    lo_pts = np.concatenate([centre - r[..., None], p[:, None, :]], axis=1)
    hi_pts = np.concatenate([centre + r[..., None], p[:, None, :]], axis=1)
    extent = hi_pts.max(axis=1) - lo_pts.min(axis=1)  # (B, 3)

    # pairwise gaps, first pair first
    clearance = np.broadcast_to(sysb.clearance, (B,))
    gap_min = np.full(B, np.inf)
    code = np.zeros(B, np.int64)
    collide = np.zeros(B, np.int64)
    close = np.zeros(B, np.int64)
    for a in range(n):
        for b in range(a + 1, n):
            d = centre[:, a] - centre[:, b]
            gap = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
            gap = gap - r[:, a] - r[:, b]
            gap_min = np.minimum(gap_min, gap)
            tag = 1000 * (a + 1) + (b + 1)
            collide = np.where((collide == 0) & (gap < 0), 1_000_000 + tag, collide)
            close = np.where((close == 0) & (gap < clearance), 2_000_000 + tag, close)

    # walls: signed distance of every sphere and of the payload point to each bound
    bounds = np.broadcast_to(sysb.bounds, (B, 3, 2))
    margin = np.full(B, np.inf)
    wall = np.zeros(B, np.int64)
    for j in range(n):
        for a in range(3):
            below = (centre[:, j, a] - r[:, j]) - bounds[:, a, 0]
            above = bounds[:, a, 1] - (centre[:, j, a] + r[:, j])
            margin = np.minimum(margin, np.minimum(below, above))
            out = (below < 0) | (above < 0)
            wall = np.where((wall == 0) & out, 3_000_000 + 1000 * (j + 1) + a, wall)
    for a in range(3):
        below = p[:, a] - bounds[:, a, 0]
        above = bounds[:, a, 1] - p[:, a]
        margin = np.minimum(margin, np.minimum(below, above))
        out = (below < 0) | (above < 0)
        wall = np.where((wall == 0) & out, 4_000_000 + a, wall)

    # cable lengths within the winch's range (VACTS; the ACTS range is [0, inf])
    rng = np.broadcast_to(sysb.length_range, (B, m, 2))
    over = length - rng[..., 1]
    under = rng[..., 0] - length
    length_violation = np.maximum(np.maximum(over, under).max(axis=1), 0.0)
    cable = np.zeros(B, np.int64)
    for i in range(m):
        cable = np.where((cable == 0) & (over[:, i] > 0), 5_000_000 + 1000 * (i + 1), cable)
        cable = np.where((cable == 0) & (under[:, i] > 0), 6_000_000 + 1000 * (i + 1), cable)

    for part in (collide, close, wall, cable):
        code = np.where(code == 0, part, code)
    violation = np.maximum(clearance - gap_min, -margin)
    violation = np.maximum(np.maximum(violation, length_violation), 0.0)
    fits = code == 0
    violation = np.where(fits, 0.0, violation)
    return FormationResult(
        cable_end=end,
        centre=centre,
        radius=np.ascontiguousarray(r),
        payload=np.ascontiguousarray(p),
        width_x=extent[:, 0],
        width_y=extent[:, 1],
        height=extent[:, 2],
        clearance_min=gap_min,
        environment_margin=margin,
        fit_violation=violation,
        fits=fits,
        exclusion=_exclusion_text(code),
    )


def _exclusion_text(code: NDArray[np.int64]) -> Coded:
    """Codes ``kind·10⁶ + 1000·a + b`` → their one-line reasons (label 0 = '')."""
    uniq, inv = np.unique(np.concatenate([[0], code]), return_inverse=True)
    texts = []
    for u in uniq.tolist():
        kind, rest = divmod(int(u), 1_000_000)
        a, b = divmod(rest, 1000)
        if kind in (3, 4):  # b is the axis
            texts.append(EXCLUSIONS[kind].format(a=a, ax=_AXES[b]))
        else:
            texts.append(EXCLUSIONS[kind].format(a=a, b=b))
    return Coded(inv[1:].astype(np.intp), np.array(texts, dtype=object))
