"""``timeseries.parquet``: the simulated logs as one tidy table, and back.

One row per (run, controller tick).  Columns carry their unit in the name (``_m``, ``_deg``,
``_N``, ``_mps`` …) and per-cable / per-multirotor / per-component indices in brackets:
``tension_N[0]`` (cable 1), ``multirotor_position_m[2][0]`` (multirotor 3, x),
``propeller_thrust_N[0][3]`` (multirotor 1, propeller 4).  ``pandas.read_parquet`` reads it
in one line; :func:`read_timeseries` rebuilds the arrays (runs, ticks, …) the figures use.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..base.errors import RunError
from ..study.storage import with_units

__all__ = ["COLUMNS", "read_timeseries", "timeseries_table"]

#: log key → (column base name, unit suffix); per-run arrays (N, K + 1, ...).
COLUMNS: dict[str, tuple[str, str]] = {
    "payload_position": ("payload_position", "_m"),
    "payload_velocity": ("payload_velocity", "_mps"),
    "payload_acceleration": ("payload_acceleration", "_mps2"),
    # rigid payload only: orientation (roll, pitch, yaw), world angular velocity and
    # acceleration, the centre of mass's acceleration, the attachment points (world)
    "payload_orientation": ("payload_orientation", "_deg"),
    "payload_angular_velocity": ("payload_angular_velocity", "_radps"),
    "payload_angular_acceleration": ("payload_angular_acceleration", "_radps2"),
    "payload_com_acceleration": ("payload_com_acceleration", "_mps2"),
    "attachment_position": ("attachment_position", "_m"),
    "multirotor_position": ("multirotor_position", "_m"),
    "multirotor_tilt": ("multirotor_tilt", "_deg"),
    "cable_length": ("cable_length", "_m"),
    "cable_distance": ("cable_distance", "_m"),
    "azimuth": ("azimuth", "_deg"),
    "inclination": ("inclination", "_deg"),
    "tension": ("tension", "_N"),
    "tension_min": ("tension_min", "_N"),
    "tension_max": ("tension_max", "_N"),
    "thrust_setpoint": ("thrust_setpoint", "_N"),
    "thrust": ("thrust", "_N"),
    "propeller_command": ("propeller_command", "_N"),
    "propeller_thrust": ("propeller_thrust", "_N"),
    "winch_speed_command": ("winch_speed_command", "_mps"),
    "winch_speed_limit": ("winch_speed_limit", "_mps"),
    "winch_speed_clipped": ("winch_speed_clipped", "_mps"),
    "winch_speed": ("winch_speed", "_mps"),
    "winch_torque": ("winch_torque", "_Nm"),
    "winch_saturated": ("winch_saturated", ""),
    "slack": ("slack", ""),
    "propeller_saturated": ("propeller_saturated", ""),
    "capacity_margin": ("capacity_margin", "_N"),
    "capacity_margin_dynamic": ("capacity_margin_dynamic", "_N"),
    "constraint_error": ("constraint_error", "_m"),
}
#: Desired trajectory (K + 1, ...), the same for every run.
DESIRED: dict[str, tuple[str, str]] = {
    "payload_position_desired": ("payload_position_desired", "_m"),
    "payload_orientation_desired": ("payload_orientation_desired", "_deg"),  # rigid payload
    "cable_length_desired": ("cable_length_desired", "_m"),
    "azimuth_desired": ("azimuth_desired", "_deg"),
    "inclination_desired": ("inclination_desired", "_deg"),
    "winch_speed_desired": ("winch_speed_desired", "_mps"),
}
_NAME = re.compile(
    r"^(?P<base>[a-z_]+?)(?P<unit>_radps2|_radps|_m|_mps2|_mps|_deg|_Nm|_N)?(?P<idx>(\[\d+\])*)$"
)


def _columns(name: str, unit: str, arr: np.ndarray, out: dict[str, Any]) -> None:
    """``arr`` (rows, *inner) as flat columns ``name+unit[i][j]``."""
    inner = arr.shape[1:]
    if not inner:
        out[f"{name}{unit}"] = arr
        return
    for idx in np.ndindex(*inner):
        label = "".join(f"[{i}]" for i in idx)
        out[f"{name}{unit}{label}"] = arr[(slice(None), *idx)]


def timeseries_table(log: dict[str, Any], margin: dict[str, Any] | None) -> pa.Table:
    """The logs of :func:`~vacts_design.maneuver.simulate.simulate_batch` (and the margin of
    :func:`~vacts_design.maneuver.margin.margin_along`) as one table, rows run-major."""
    N, T = log["payload_position"].shape[:2]
    cols: dict[str, Any] = {
        "run": np.repeat(np.asarray(log["runs"], dtype=np.int32), T),
        "tick": np.tile(np.arange(T, dtype=np.int32), N),
        "time_s": np.tile(np.asarray(log["time"], dtype=float), N),
    }
    data = dict(log)
    if margin is not None:
        data.update(
            {k: margin[k] for k in ("capacity_margin", "capacity_margin_dynamic")},
            tension_min=margin["tension_min"],
            tension_max=margin["tension_max"],
        )
    for key, (name, unit) in DESIRED.items():
        if key not in data:
            continue
        v = np.asarray(data[key])
        _columns(name, unit, np.tile(v, (N,) + (1,) * (v.ndim - 1)), cols)
    for key, (name, unit) in COLUMNS.items():
        if key not in data:
            continue
        v = np.asarray(data[key])
        _columns(name, unit, v.reshape(N * T, *v.shape[2:]), cols)
    fields = []
    arrays = []
    for name, v in cols.items():
        a = pa.array(v)
        arrays.append(a)
        fields.append(pa.field(name, a.type))
    meta: dict[bytes | str, bytes | str] = {
        "vacts.kind": "maneuver timeseries",
        "vacts.runs": str(N),
    }
    return pa.Table.from_arrays(arrays, schema=with_units(pa.schema(fields, metadata=meta)))


def read_timeseries(path: str | Path) -> dict[str, Any]:
    """``timeseries.parquet`` as the arrays of the logs: per-run keys (N, K + 1, ...),
    ``time`` (K + 1,), ``runs`` (N,), desired keys (K + 1, ...)."""
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise RunError(f"{path}: cannot read the time series: {exc}") from exc
    run = table.column("run").to_numpy()
    runs = np.unique(run)
    N = runs.size
    T = len(table) // max(N, 1)
    if N * T != len(table):
        raise RunError(f"{path}: {len(table)} rows are not runs × ticks")
    groups: dict[str, list[tuple[tuple[int, ...], np.ndarray]]] = {}
    for name in table.column_names:
        m = _NAME.match(name)
        if m is None or name in ("run", "tick", "time_s"):
            continue
        idx = tuple(int(x) for x in re.findall(r"\[(\d+)\]", m.group("idx")))
        groups.setdefault(m.group("base"), []).append((idx, table.column(name).to_numpy()))
    out: dict[str, Any] = {
        "time": table.column("time_s").to_numpy()[:T],
        "runs": run[::T],
    }
    for base, items in groups.items():
        shape = tuple(max(i[k] for i, _ in items) + 1 for k in range(len(items[0][0])))
        first = items[0][1]
        arr = np.empty((N, T, *shape), dtype=first.dtype)
        for idx, col in items:
            at: tuple[slice | int, ...] = (slice(None), slice(None), *idx)
            arr[at] = col.reshape(N, T)
        if base.endswith("_desired"):
            arr = arr[0]
        out[base] = arr
    return out
