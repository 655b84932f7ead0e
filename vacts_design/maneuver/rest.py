"""Where the cables leave the multirotors, and a rigid payload at rest (eqs. 1, 14, 20).

* :func:`cable_exits`: the exit point x_I of every cable (guide point, centre of mass for
  the ACTS, or the drum's tangent point at a given attitude, then held fixed) and the winch
  parameters of its servo.
* :func:`rigid_rest`: a rigid payload held at rest in a given pose by the W⁺ tensions of
  the 6-D wrench matrix (eq. 14 with eq. 16), the multirotors' thrusts (eq. 20) and
  attitudes, every multirotor where its cables put it.
* :func:`rigid_start`: the start of a rigid-payload maneuver: the drum exits at the rest
  attitudes and, for multirotors carrying two cables (s_j = 2), a consistent geometry.

Two cables on one multirotor are not independent: the multirotor's pose sets both cables'
directions and lengths, so a config's cable angles (a wrench-analysis design, where each
cable's direction is a free parameter) cannot in general be flown.  The start places such a
multirotor at the mean of its cables' placements, level (SPEC §5), and then takes the
directions and lengths its exit points give at its rest attitude (a fixed point: the
attitude depends on the tensions, which depend on the directions).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.dynamics import tension_distribution
from ..model.geometry import cable_direction, rot_z, rpy_matrix
from ..model.statics import attitude
from ..model.system import SystemBatch
from ..model.winch import drum_exit
from .controller import PayloadBody

__all__ = [
    "CableExits",
    "cable_exits",
    "payload_body",
    "radial_headings",
    "rigid_rest",
    "rigid_start",
    "world_directions",
]

_Array = NDArray[np.float64]


def payload_body(sysb: SystemBatch) -> PayloadBody:
    """The rigid payload of a one-design batch (config ``payload``: inertia about the centre
    of mass, centre of mass and each cable's attachment, payload frame)."""
    return PayloadBody(
        inertia=np.array(sysb.payload_inertia[0], dtype=float),
        com=np.array(sysb.payload_com[0], dtype=float),
        attachments=np.array(sysb.attachments[0][list(sysb.cable_attachment)], dtype=float),
    )


def world_directions(xd: _Array, m: int) -> _Array:
    """World cable directions ``R_p u_i`` (T, m, 3) of rigid-payload task states ``xd``
    (T, 6 + 3m): the payload's roll/pitch/yaw and the cables' payload-frame angles."""
    u = cable_direction(xd[:, 6 : 6 + 2 * m : 2], xd[:, 7 : 7 + 2 * m : 2])
    return np.einsum("tab,tmb->tma", rpy_matrix(xd[:, 3:6]), u)


def radial_headings(quad: NDArray[np.intp], u_world: _Array, n: int) -> _Array:
    """The ``radial`` heading of each multirotor (..., n): the world azimuth of its cable, or
    of the sum of its two cables' directions (as the wrench analysis, SPEC §2)."""
    out = np.empty((*u_world.shape[:-2], n))
    for j in range(n):
        mine = np.flatnonzero(quad == j)
        v = u_world[..., mine[0], :] if mine.size == 1 else u_world[..., mine, :].sum(axis=-2)
        out[..., j] = np.arctan2(v[..., 1], v[..., 0])
    return out


@dataclass
class CableExits:
    """Per cable (m,): where it leaves its multirotor and its winch's servo."""

    point: _Array
    """Exit point x_I, multirotor frame (m, 3), m."""
    torque_per_tension: _Array
    """Winch torque per newton of tension (m,), m (0 without a winch)."""
    drum_radius: _Array
    torque_max: _Array
    no_load_speed: _Array
    time_constant: _Array
    drum_inertia: _Array
    drums: list[tuple[int, Any]]
    """(cable, exit spec) of every ``drum`` exit (its point depends on the attitude)."""


def cable_exits(
    sysb: SystemBatch, system: dict, quad: NDArray[np.intp], R0: _Array, u0: _Array
) -> CableExits:
    """Exit points and winch parameters of every cable: the guide point, the centre of mass
    (ACTS), or the drum's tangent point for the attitude ``R0`` (per cable, (m, 3, 3)) of
    its multirotor and the world direction ``u0`` (m, 3) of the cable."""
    m = len(quad)
    quads = system["quadrotors"]
    out = CableExits(
        np.zeros((m, 3)), np.zeros(m), np.zeros(m), np.full(m, np.inf), np.zeros(m),
        np.ones(m), np.zeros(m), [],
    )  # fmt: skip
    for i in range(m):
        j = int(quad[i])
        ex = sysb.multirotors[j].exits[sysb.cables_of(j).index(i)]
        if ex.kind == "com":
            out.point[i] = sysb.multirotors[j].x_G[0]
            continue
        w = system["cables"][i]["winch"]
        spec = quads[j]["winches"][w]
        out.drum_radius[i] = ex.drum_radius[0]
        out.torque_max[i] = ex.torque_max[0]
        out.no_load_speed[i] = spec["no_load_speed"]
        out.time_constant[i] = spec["time_constant"]
        out.drum_inertia[i] = spec["drum_inertia"]
        if ex.kind == "guide":
            out.point[i] = ex.point[0]
            out.torque_per_tension[i] = ex.drum_radius[0]
        else:
            _drum(out, i, ex, R0[i], u0[i])
            out.drums.append((i, ex))
    return out


def _drum(out: CableExits, i: int, ex: Any, R: _Array, u: _Array) -> None:
    x_I, tau = drum_exit(
        R.T @ u, ex.offset[0], ex.R_w[0], ex.drum_radius[0], ex.exit_offset[0], ex.wind[0]
    )
    out.point[i] = x_I
    out.torque_per_tension[i] = float(tau)


def rigid_rest(
    x_t: _Array,
    body: PayloadBody,
    quad: NDArray[np.intp],
    mass: _Array,
    exit_pt: _Array,
    gravity: _Array,
    modes: Sequence[str],
    fixed: _Array,
    payload_mass: _Array,
    external_force: _Array,
    pair_positions: _Array | None = None,
    iterations: int = 100,
) -> dict[str, _Array]:
    """A rigid payload at rest at the task state ``x_t`` (6 + 3m), for N runs' payload
    masses (N,) and external forces (N, 3) (at the centre of mass).

    Tensions ``t = W⁺ w`` (eq. 14 with the 6-D wrench matrix of eq. 16: the weight and the
    external force with their moments about P), thrusts of eq. (20), attitudes from thrust
    and heading (:func:`~vacts_design.model.statics.attitude`), each single-cable
    multirotor at its cable's end (eq. 1).  A multirotor carrying two cables is held at
    ``pair_positions`` instead: its cables run from their attachments to its exit points,
    which its attitude moves, so directions, tensions and attitude are iterated to their
    fixed point (the exit points are centimetres from the centroid: a contraction).

    Returns ``t`` (N, m), world directions ``u`` (N, m, 3), lengths ``l`` (N, m), attitudes
    ``R`` (N, n, 3, 3), centroids ``xJ`` (N, n, 3), thrust vectors ``f`` (N, n, 3) and
    headings ``psi`` (N, n).
    """
    n, m = len(modes), len(quad)
    N = payload_mass.shape[0]
    g = -float(gravity[2])
    Rp = rpy_matrix(x_t[3:6])
    xP = x_t[:3]
    rB = body.attachments @ Rp.T  # P → B_i, world
    rC = Rp @ body.com
    uw = np.broadcast_to(world_directions(x_t[None], m)[0], (N, m, 3)).copy()
    l = np.broadcast_to(x_t[6 + 2 * m :], (N, m)).copy()
    count = np.bincount(quad, minlength=n)
    paired = count[quad] > 1
    E = np.zeros((n, m))
    E[quad, np.arange(m)] = 1.0
    F = payload_mass[:, None] * np.array([0.0, 0.0, g]) - external_force
    c = np.concatenate([F, np.cross(rC, F)], axis=-1)
    radial = [j for j, mode in enumerate(modes) if mode == "radial"]
    R = np.full((N, n, 3, 3), np.nan)
    for it in range(iterations):
        W = np.concatenate([np.swapaxes(uw, -1, -2), np.swapaxes(np.cross(rB, uw), -1, -2)], -2)
        t = tension_distribution(W, np.eye(6), None, c).tension
        f = np.einsum("jm,nma->nja", E, t[..., None] * uw)
        f[..., 2] += mass * g
        psi = np.broadcast_to(fixed, (N, n)).copy()
        if radial:
            psi[:, radial] = radial_headings(quad, uw, n)[:, radial]
        R_new = attitude(f, psi)
        done = it > 0 and float(np.max(np.abs(R_new - R))) <= 1e-15
        R = R_new
        if not paired.any() or done:
            break
        assert pair_positions is not None
        rI = np.einsum("nmab,mb->nma", R[:, quad], exit_pt)
        d = pair_positions[quad] + rI - (xP + rB)
        dist = np.sqrt(np.sum(d * d, axis=-1))
        uw = np.where(paired[:, None], d / dist[..., None], uw)
        l = np.where(paired, dist, l)
    rI = np.einsum("nmab,mb->nma", R[:, quad], exit_pt)
    ends = xP + rB + l[..., None] * uw - rI  # the centroid each cable places
    xJ = np.einsum("jm,nma->nja", E, ends) / count[:, None]
    if paired.any():
        assert pair_positions is not None
        held = count > 1
        xJ[:, held] = pair_positions[held]
    return {"t": t, "u": uw, "l": l, "R": R, "xJ": xJ, "f": f, "psi": psi}


def rigid_start(
    exits: CableExits,
    body: PayloadBody,
    x_t: _Array,
    quad: NDArray[np.intp],
    mass: _Array,
    modes: Sequence[str],
    fixed: _Array,
    payload_mass: float,
    gravity: _Array,
) -> tuple[_Array, _Array | None]:
    """The start of a rigid-payload maneuver at the task state ``x_t``: the drum exits moved
    to the rest attitudes (in place on ``exits``; three passes, the tangent point moves by
    less than the drum radius) and, with two cables on a multirotor, the change ``delta`` of
    the task state (k,) that makes the start consistent (its paired cables' angles and
    lengths) and the multirotors' centroids (n, 3); ``delta`` is zero and the centroids None
    without pairs."""
    n, m = len(modes), len(quad)
    count = np.bincount(quad, minlength=n)
    paired = count[quad] > 1
    pair_positions = None
    if paired.any():
        # the multirotor at the mean of its cables' placements, level (SPEC §5)
        uw = world_directions(x_t[None], m)[0]
        psi = np.broadcast_to(fixed, (n,)).copy()
        radial = [j for j, mode in enumerate(modes) if mode == "radial"]
        psi[radial] = radial_headings(quad, uw, n)[radial]
        Rp = rpy_matrix(x_t[3:6])
        ends = x_t[:3] + body.attachments @ Rp.T + x_t[6 + 2 * m :, None] * uw
        ends = ends - np.einsum("mab,mb->ma", rot_z(psi)[quad], exits.point)
        E = np.zeros((n, m))
        E[quad, np.arange(m)] = 1.0
        pair_positions = E @ ends / count[:, None]
    one, zero = np.array([payload_mass]), np.zeros((1, 3))
    args = (body, quad, mass)
    for _ in range(3 if exits.drums else 0):
        rest = rigid_rest(x_t, *args, exits.point, gravity, modes, fixed, one, zero, pair_positions)
        for i, ex in exits.drums:
            _drum(exits, i, ex, rest["R"][0, quad[i]], rest["u"][0, i])
    delta = np.zeros_like(x_t)
    if pair_positions is not None:
        rest = rigid_rest(x_t, *args, exits.point, gravity, modes, fixed, one, zero, pair_positions)
        u = rpy_matrix(x_t[3:6]).T @ rest["u"][0].T  # payload frame (3, m)
        sel = np.flatnonzero(paired)
        delta[6 + 2 * sel] = np.arctan2(u[1, sel], u[0, sel]) - x_t[6 + 2 * sel]
        delta[7 + 2 * sel] = np.arccos(np.clip(u[2, sel], -1.0, 1.0)) - x_t[7 + 2 * sel]
        delta[6 + 2 * m + sel] = rest["l"][0, sel] - x_t[6 + 2 * m + sel]
    return delta, pair_positions
