"""The capacity margin γ along a simulated trajectory (issue 14): does the design keep its
wrench margin *during* the maneuver?

Every logged instant is one design for :func:`vacts_design.model.pipeline.evaluate_batch`:
the system config with the instantaneous cable directions (measured from the simulated
state, so a multirotor that drifts changes its cable's direction) and lengths, and each
run's true payload mass.  Two task wrench sets are evaluated:

* **quasi-static** — the config's own (weight + ``task.external_wrench``), what the wrench
  analysis of the design assumes;
* **dynamic** — that set shifted by what the cables actually had to supply on top of it
  (eq. 14: ``W t = m_p ẍ_p − m_p g − f_e``): the payload's inertial force ``−m_p ẍ_p`` and the
  run's external force ``f_e``.  A rigid payload (6-D wrench set, eqs. 12-13 about P): the
  shift is ``[f_e − m_p a_C; r_C × (f_e − m_p a_C) − (I_C ω̇_p + ω_p × I_C ω_p)]`` with its
  centre of mass's acceleration ``a_C``, ``r_C = R_p x_C`` and the inertia ``I_C`` about C in
  world axes: the platform's rotational inertia is in it.  The instant's orientation is a
  design parameter (``payload.orientation``) with the cables' payload-frame angles.

The tension space of each instant is the wrench analysis' (quasi-static multirotors at
rest, SPEC §2): the multirotors' own accelerations and their attitude errors are not in it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..config.paths import set_path
from ..model.geometry import rpy_matrix
from ..model.pipeline import evaluate_batch

__all__ = ["CHUNK", "margin_along"]

#: Instants evaluated per call of evaluate_batch (bounds the memory of long Monte Carlo runs).
CHUNK = 20_000


def _external(system: dict, d: int = 3) -> tuple[dict, NDArray[np.float64], str]:
    """The system with a task set that can be shifted per design, the set as an array and
    its kind (``box`` (d, 2) rows [lo, hi], or ``vertices`` (V, d)); d = 3 (point mass) or
    6 (rigid body)."""
    ext = system["task"]["external_wrench"]
    if ext is None:
        return (
            set_path(system, "task.external_wrench", [[0.0] * d]),
            np.zeros((1, d)),
            "vertices",
        )
    arr = np.asarray(ext, dtype=float)
    kind = "box" if arr.shape == (d, 2) else "vertices"
    return system, arr, kind


def _rigid_shift(system: dict, log: dict[str, Any]) -> NDArray[np.float64]:
    """The 6-D shift of the task set at every instant (N·T, 6): module docstring."""
    az = np.asarray(log["azimuth"])
    N, T = az.shape[:2]
    mass = np.repeat(np.asarray(log["payload_mass"]), T)[:, None]
    fe = np.repeat(np.asarray(log["external_force"]), T, axis=0)
    a = np.asarray(log["payload_com_acceleration"]).reshape(N * T, 3)
    w = np.asarray(log["payload_angular_velocity"]).reshape(N * T, 3)
    alpha = np.asarray(log["payload_angular_acceleration"]).reshape(N * T, 3)
    Rp = rpy_matrix(np.radians(np.asarray(log["payload_orientation"]).reshape(N * T, 3)))
    payload = system["payload"]
    I_C = Rp @ np.asarray(payload["inertia"], dtype=float) @ np.swapaxes(Rp, -1, -2)
    r_C = Rp @ np.asarray(payload["com"], dtype=float)
    force = fe - mass * a
    euler = np.einsum("nab,nb->na", I_C, alpha) + np.cross(w, np.einsum("nab,nb->na", I_C, w))
    return np.concatenate([force, np.cross(r_C, force) - euler], axis=-1)


def margin_along(
    system: dict, log: dict[str, Any], *, source: str = "<system>"
) -> dict[str, NDArray]:
    """γ (quasi-static and dynamic), the tension bounds and the status of every logged
    instant of every run, arrays (N, K + 1) (bounds (N, K + 1, m)).

    ``log`` is what :func:`vacts_design.maneuver.simulate.simulate_batch` returns.
    """
    az = np.asarray(log["azimuth"])
    N, T, m = az.shape
    inc = np.asarray(log["inclination"]).reshape(N * T, m)
    dist = np.asarray(log["cable_distance"]).reshape(N * T, m)
    mass = np.repeat(np.asarray(log["payload_mass"]), T)
    acc = np.asarray(log["payload_acceleration"]).reshape(N * T, 3)
    fe = np.repeat(np.asarray(log["external_force"]), T, axis=0)
    shift = fe - mass[:, None] * acc  # what the cables supply beyond the quasi-static set
    rigid = system["payload"]["type"] == "rigid_body"
    if rigid:
        shift = _rigid_shift(system, log)
        rpy = np.asarray(log["payload_orientation"]).reshape(N * T, 3)
    az = az.reshape(N * T, m)
    sys2, ext, kind = _external(system, 6 if rigid else 3)
    out = {
        "capacity_margin": np.empty(N * T),
        "capacity_margin_dynamic": np.empty(N * T),
        "tension_min": np.empty((N * T, m)),
        "tension_max": np.empty((N * T, m)),
        "status": np.empty(N * T, dtype=object),
        "status_dynamic": np.empty(N * T, dtype=object),
    }
    for a in range(0, N * T, CHUNK):
        b = min(a + CHUNK, N * T)
        ov: dict[str, Any] = {"payload.mass": mass[a:b]}
        for i in range(m):
            ov[f"cables[{i}].azimuth"] = az[a:b, i]
            ov[f"cables[{i}].inclination"] = inc[a:b, i]
            ov[f"cables[{i}].length"] = dist[a:b, i]
        if rigid:
            ov["payload.orientation"] = rpy[a:b]
        B = b - a
        stat = np.broadcast_to(ext, (B, *ext.shape))
        qs = evaluate_batch(
            sys2,
            {**ov, "task.external_wrench": stat},
            size=B,
            source=source,
            metrics=("capacity_margin",),
        )
        if kind == "box":
            dyn_ext = stat + shift[a:b, :, None]
        else:
            dyn_ext = stat + shift[a:b, None, :]
        dyn = evaluate_batch(
            sys2,
            {**ov, "task.external_wrench": dyn_ext},
            size=B,
            source=source,
            metrics=("capacity_margin",),
        )
        out["capacity_margin"][a:b] = qs.capacity_margin
        out["capacity_margin_dynamic"][a:b] = dyn.capacity_margin
        out["tension_min"][a:b] = qs.tension.lo
        out["tension_max"][a:b] = qs.tension.hi
        out["status"][a:b] = qs.status
        out["status_dynamic"][a:b] = dyn.status
    return {k: v.reshape(N, T, m) if v.ndim == 2 else v.reshape(N, T) for k, v in out.items()}
