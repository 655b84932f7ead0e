"""From a validated system config (+ per-design overrides) to batched model arrays.

A *batch* is one system structure (number of multirotors, cables, layouts, exit models,
yaw policies) with every numeric parameter given per design point.  Overrides map key paths
of the config (``quadrotors[0].winches[0].drum_radius``, ``cables[*].inclination``,
``quadrotors[1].com[2]``) to arrays whose first axis is the design axis; everything else is
broadcast from the config.  YAML units (degrees) are converted to SI radians here.
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import ConfigError, Prose
from ..config.paths import expand_path, get_path, set_path
from ..config.schema import (
    MAX_MAGNITUDE,
    PROPELLER_RADIUS,
    default_environment,
    validate_system,
    with_environment,
)
from .geometry import rpy_matrix
from .propellers import allocation_matrix, layout_geometry
from .tension import CableExit, MultirotorStatics
from .thrust import ThrustModel
from .winch import winch_rotation

__all__ = ["SystemBatch", "build_system"]

#: Leaf names whose values are angles in degrees in YAML.
_DEGREES = {"azimuth", "inclination", "rot_z", "yaw", "orientation"}
#: Numeric range constraints applied to swept values (leaf name -> (kind, bound)), the same
#: as the schema's (config.SYSTEM_SCHEMA) for the numeric leaves a sweep can reach.
_RANGES: dict[str, tuple[str, float]] = {
    "mass": (">", 0.0),
    "length": (">", 0.0),
    "gravity": (">", 0.0),
    "moment_scale": (">", 0.0),
    "arm_length": (">", 0.0),
    "kf": (">", 0.0),
    "km": (">", 0.0),
    "thrust_min": (">=", 0.0),
    "thrust_max": (">", 0.0),
    "drum_radius": (">=", 0.0),
    "exit_offset": ("any", 0.0),
    "torque_max": (">", 0.0),
    "tension_min": (">=", 0.0),
    "no_load_speed": (">", 0.0),
    "time_constant": (">", 0.0),
    "drum_inertia": (">=", 0.0),
    "radius": (">=", 0.0),
    "clearance": (">=", 0.0),
    "length_range": (">", 0.0),
}


@dataclass(frozen=True)
class SystemBatch:
    """Batched arrays of one system structure (B design points).

    Angles are in radians; every array has the design axis first.
    """

    size: int
    architecture: str
    payload_type: str
    dim: int
    gravity: NDArray[np.float64]
    payload_mass: NDArray[np.float64]
    payload_com: NDArray[np.float64]
    payload_inertia: NDArray[np.float64]
    payload_rotation: NDArray[np.float64]
    attachments: NDArray[np.float64]
    tension_min: NDArray[np.float64]
    moment_scale: NDArray[np.float64]
    azimuth: NDArray[np.float64]
    inclination: NDArray[np.float64]
    length: NDArray[np.float64]
    cable_quadrotor: tuple[int, ...]
    cable_winch: tuple[int | None, ...]
    cable_attachment: tuple[int, ...]
    quadrotor_mass: NDArray[np.float64]
    multirotor_mass: NDArray[np.float64]
    multirotors: tuple[MultirotorStatics, ...]
    yaw_mode: tuple[str, ...]
    yaw_angle: NDArray[np.float64]
    external: NDArray[np.float64] | None
    # the environment geometry (SPEC §5; model.formation)
    #: payload position, world frame (B, 3), m
    payload_position: NDArray[np.float64] | None = None
    #: walls of the free space (B, 3, 2): [lower, upper] per world axis, ±inf = unbounded
    bounds: NDArray[np.float64] | None = None
    #: smallest allowed gap between two multirotor spheres (B,), m
    clearance: NDArray[np.float64] | None = None
    #: radius of each multirotor's sphere (B, n), m
    radius: NDArray[np.float64] | None = None
    #: cable lengths each winch can hold (B, m, 2), m ([0, inf] for the ACTS: fixed cables)
    length_range: NDArray[np.float64] | None = None
    #: the config names an environment (then ``fits`` is a constraint of every design)
    has_environment: bool = False

    @property
    def n_multirotors(self) -> int:
        return len(self.multirotors)

    @property
    def n_cables(self) -> int:
        return len(self.cable_quadrotor)

    def cables_of(self, j: int) -> list[int]:
        """Indices of the cables carried by multirotor j."""
        return [i for i, q in enumerate(self.cable_quadrotor) if q == j]


def _compact(x: NDArray) -> NDArray:
    """``x[:1]`` when every design has the same value (computed once, broadcast later)."""
    return x[:1] if np.all(x == x[:1]) else x


def _lean(x: NDArray) -> NDArray:
    """``x[:1]`` when ``x`` is a broadcast view (one value for every design), else ``x``:
    arithmetic on it then costs one element, and the result broadcasts like ``x``."""
    return x[:1] if x.ndim and x.shape[0] > 1 and x.strides[0] == 0 else x


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


def _leaf_name(path: str) -> str:
    name = path.rsplit(".", 1)[-1]
    return name.split("[", 1)[0]


#: (config key, override key) → its concrete paths and the config's values there (the
#: normalized config never changes, so neither do they).
_PATHS: dict[tuple[bytes, str], list[tuple[str, Any]]] = {}


def _concrete(data: dict, key: str, source: str, config: bytes | None) -> list[tuple[str, Any]]:
    """``[(path, value)]`` of every concrete path of override ``key``, kept per config."""
    got = None if config is None else _PATHS.get((config, key))
    if got is None:
        got = [(c, get_path(data, c)) for c in expand_path(data, key, source=source)]
        if config is not None:
            if len(_PATHS) >= 64 * _CACHE_MAX:
                _PATHS.clear()
            _PATHS[config, key] = got
    return got


def _section(value: Any) -> str:
    """What a config value that is no leaf holds ('a mapping', 'a list of mappings'), or ''."""
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        return "a list of mappings"
    return ""


def _numeric_leaf(value: Any) -> bool:
    """Whether a config value is a number or a vector of numbers."""
    if isinstance(value, list):
        return bool(value) and all(_is_number(v) for v in value)
    return _is_number(value)


def _split_overrides(
    data: dict,
    overrides: Mapping[str, ArrayLike],
    size: int | None,
    source: str,
    config: bytes | None = None,
) -> tuple[dict, dict[str, NDArray], int]:
    """Expand wildcards, apply constant structural overrides, return numeric ones as arrays
    (``config``: the cache key of ``data``, to keep the expansions)."""
    numeric: dict[str, NDArray] = {}
    sizes: dict[int, str] = {}  # each length along the design axis → the first key with it
    structural: dict[str, Any] = {}
    for key, values in overrides.items():
        arr = np.asarray(values)
        if arr.ndim == 0:
            arr = arr[None]
        if arr.shape[0] == 0:
            raise ConfigError(source, key, "one value, or one per design", Prose("no values"))
        as_float: dict[tuple, NDArray] = {}  # one array per shape: wildcard paths share it
        for concrete, base in _concrete(data, key, source, config):
            inner = "a section" if concrete == "environment" else _section(base)  # (or null)
            if inner:  # a number there would be stored and never read
                raise ConfigError(
                    source, concrete, "a key path to a number or a vector of numbers",
                    Prose(f"a path to {inner}"),
                )  # fmt: skip
            text = arr.dtype.kind in "USb"  # (yaw takes text or a heading in degrees)
            if text and _numeric_leaf(base) and _leaf_name(concrete) != "yaw":
                raise ConfigError(source, concrete, "numbers", arr.ravel()[0].item())
            if arr.dtype.kind in "fiu" and not isinstance(base, str | bool):
                shape = np.shape(base) if isinstance(base, list) else ()
                if shape not in as_float:  # our own copy, read-only: the batch may share it
                    as_float[shape] = arr.astype(float)
                    as_float[shape].flags.writeable = False
                val = as_float[shape]
                if shape and val.shape == shape:  # one vector value, not a batch of scalars
                    val = val[None]
                if val.shape[1:] != shape and val.size != val.shape[0] * int(np.prod(shape)):
                    raise ConfigError(
                        source,
                        concrete,
                        f"override values of shape (B{''.join(f', {n}' for n in shape)})",
                        val.shape,
                    )
                numeric[concrete] = val
                sizes.setdefault(val.shape[0], key)
                continue
            flat = arr.reshape(arr.shape[0], -1) if arr.dtype.kind != "O" else arr
            first = flat[0]
            same = all(np.array_equal(np.asarray(first), np.asarray(v)) for v in flat[1:])
            if not same:
                raise ConfigError(
                    source,
                    concrete,
                    "one value for every design of a batch (non-numeric parameters are "
                    "grouped by the study runner)",
                    list(np.unique(arr.astype(str)))[:4],
                )
            sizes.setdefault(arr.shape[0], key)
            value = arr[0]
            structural[concrete] = value.item() if isinstance(value, np.generic) else value
    if size is None:
        size = max(sizes) if sizes else 1
        given = f"set by {sizes[size]}" if size > 1 else ""
    else:
        given = f"size={size}"
    bad = sorted(n for n in sizes if n not in (1, size))
    if bad:
        length = f"{size} (the batch size, {given}) or 1" if given else f"{size}"
        raise ConfigError(
            source, sizes[bad[0]], f"an array of length {length}",
            Prose(f"an array of length {bad[0]}"),
        )  # fmt: skip
    for key, value in structural.items():
        if isinstance(value, np.ndarray):
            value = value.tolist()
        data = set_path(data, key, value)
    return data, numeric, size


def _in_range(path: str, arr: NDArray) -> bool:
    """Whether ``arr`` passes every check of :func:`_check_ranges`, from its smallest and
    largest value (two passes instead of a dozen; NaN propagates into both).  False sends
    it to the element-wise checks, which name the first bad value."""
    if arr.size == 0 or arr.dtype.kind != "f":
        return False
    name = _leaf_name(path)
    lo, hi = float(arr.min()), float(arr.max())
    if name == "torque_max":
        ok = lo > -math.inf and lo == lo  # no NaN nor -inf (+inf: no limit)
    else:
        ok = math.isfinite(lo) and math.isfinite(hi)
        ok = ok and max(-lo, hi) <= MAX_MAGNITUDE
    if not ok:
        return False
    kind, bound = _RANGES.get(name, ("any", 0.0))
    if name == "mass" and (path.startswith("payload") or ".winches[" in path):
        kind = ">="
    if name == "inclination" and (lo < 0 or hi > 180):
        return False
    if name == "wind":
        return False
    if kind == ">":
        return lo > bound
    if kind == ">=":
        return lo >= bound
    return True


def _check_ranges(numeric: dict[str, NDArray], source: str) -> None:
    for path, arr in numeric.items():
        if _in_range(path, arr):
            continue
        finite = np.isfinite(arr)
        name = _leaf_name(path)
        if name == "torque_max":
            finite = finite | (arr == np.inf)
        if not np.all(finite):
            raise ConfigError(source, path, "finite numbers", arr[~finite][0].item())
        kind, bound = _RANGES.get(name, ("any", 0.0))
        if name == "mass" and (path.startswith("payload") or ".winches[" in path):
            kind = ">="  # payload and winch masses may be zero; a multirotor's may not
        big = np.abs(arr) > MAX_MAGNITUDE
        if name != "torque_max" and np.any(big):
            raise ConfigError(source, path, f"numbers of magnitude <= {MAX_MAGNITUDE:g}",
                              arr[big][0].item())  # fmt: skip
        if name == "inclination" and np.any((arr < 0) | (arr > 180)):
            bad = arr[(arr < 0) | (arr > 180)][0].item()
            raise ConfigError(source, path, "numbers in [0, 180] (degrees)", bad)
        if name == "wind" and np.any((arr != 1) & (arr != -1)):
            raise ConfigError(source, path, "1 or -1", arr[(arr != 1) & (arr != -1)][0].item())
        if kind == ">" and np.any(arr <= bound):
            raise ConfigError(source, path, f"numbers > {bound:g}", arr[arr <= bound][0].item())
        if kind == ">=" and np.any(arr < bound):
            raise ConfigError(source, path, f"numbers >= {bound:g}", arr[arr < bound][0].item())


#: Validated configs by their pickle (the normalized dict itself: build_system never
#: changes it), and per (config, batch size) the parts of a batch no override touches:
#: broadcast views of leaves, multirotor statics (read-only, so shared between batches).
_NORMALIZED: dict[bytes, dict] = {}
_TEMPLATES: dict[tuple[bytes, int], dict] = {}
_CACHE_MAX = 32


def _normalized(data: Any, source: str) -> tuple[dict, bytes | None]:
    """``validate_system(data)`` and its cache key: the same normalized dict for equal
    configs (not a copy; the caller must not change it).

    The key is the config's pickle: equal bytes rebuild an equal config, types included
    (``1``, ``1.0`` and ``True`` differ), so a hit is never a different config; a config
    equal to a cached one but pickled otherwise (an object shared twice instead of two
    equal ones) is only validated again.  It costs 11 µs where ``repr`` cost 70 µs of every
    ``evaluate_batch`` call (floats formatted as text)."""

    try:
        key: bytes | None = pickle.dumps(data, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # an object that cannot be pickled: validated (and rejected) below
        key = None
    if key is not None and key in _NORMALIZED:
        return _NORMALIZED[key], key
    out = validate_system(data, source=source)
    if key is not None:
        _evict(_NORMALIZED)
        _NORMALIZED[key] = out
    return out, key


def _template(key: bytes | None, B: int) -> dict:
    if key is None:
        return {}
    memo = _TEMPLATES.get((key, B))
    if memo is None:
        _evict(_TEMPLATES)
        memo = _TEMPLATES[(key, B)] = {}
    return memo


def _evict(cache: dict) -> None:
    """Drop the oldest entry of a full cache (another thread may be doing the same)."""
    if len(cache) >= _CACHE_MAX:
        try:
            del cache[next(iter(cache))]
        except (StopIteration, KeyError, RuntimeError):
            pass


def _cuts(key: str) -> list[int]:
    """Where ``key`` can be cut into a path it overrides part of: its end and each ``[``."""
    return [i for i, c in enumerate(key) if c == "["] + [len(key)]


class _Leaves:
    """Numeric leaves of a config broadcast over the batch, with overrides applied."""

    def __init__(
        self, data: dict, numeric: dict[str, NDArray], size: int, memo: dict | None = None
    ):
        self.data = data
        self.numeric = numeric
        self.size = size
        self.memo = {} if memo is None else memo  # untouched leaves of this config and size
        # every path an override touches: itself and its prefixes up to each "[" (the
        # override ``offset[2]`` touches ``offset``)
        self._touched = {k[:i] for k in numeric for i in _cuts(k)}
        # every key and its prefixes before each "." and "[": touched() in one lookup
        self._under = {k[:i] for k in numeric for i, c in enumerate(k) if c in ".["}
        self._under.update(numeric)
        # leaves some override sets one element of (``offset[2]``): built up key by key
        self._indexed = {
            k[:i] for k in numeric for i, c in enumerate(k) if c == "[" and "." not in k[i:]
        }

    def touched(self, prefix: str) -> bool:
        """Whether an override sets ``prefix`` or a leaf under it (a key equal to it, or
        starting with it followed by ``.`` or ``[``)."""
        return prefix in self._under

    def get(self, path: str, shape: tuple[int, ...] = (), degrees: bool = False) -> NDArray:
        if path not in self._touched:  # one value for every design: a read-only broadcast view
            view = self.memo.get((path, shape, degrees))
            if view is None:
                value = get_path(self.data, path)
                value = np.asarray(np.inf if value is None else value, dtype=float)
                value = np.deg2rad(value) if degrees else value
                view = np.broadcast_to(value, (self.size, *shape))
                self.memo[path, shape, degrees] = view
            return view
        whole = self.numeric.get(path)
        if whole is not None and path not in self._indexed and len(whole) == self.size:
            # set whole by one override: its values (the read-only copy _split_overrides
            # made, shared by the paths of a wildcard), the same numbers as below
            rows = whole.reshape(self.size, *shape)
            return np.deg2rad(rows) if degrees else rows
        base = get_path(self.data, path)
        base = np.inf if base is None else base
        base = np.asarray(base, dtype=float)
        out = np.array(np.broadcast_to(base, (self.size, *shape)))
        for key, arr in self.numeric.items():
            if key == path:
                out[...] = np.broadcast_to(arr.reshape(arr.shape[0], *shape), out.shape)
            elif key.startswith(path + "["):
                idx = tuple(int(p.rstrip("]")) for p in key[len(path) + 1 :].split("["))
                at: tuple[slice | int, ...] = (slice(None), *idx)
                out[at] = np.broadcast_to(arr, (self.size,))
        return np.deg2rad(out) if degrees else out


def _per_cable(leaves: _Leaves, m: int, name: str, degrees: bool) -> NDArray:
    """``cables[i].<name>`` of every cable, (B, m); made once per config and size (read-only)
    when no override touches any of them."""
    paths = [f"cables[{i}].{name}" for i in range(m)]
    untouched = not any(leaves.touched(p) for p in paths)
    got = leaves.memo.get(("per_cable", name)) if untouched else None
    if got is None:
        if untouched:
            got = np.stack([leaves.get(p, degrees=degrees) for p in paths], -1)
            got.flags.writeable = False
            leaves.memo["per_cable", name] = got
            return got
        # swept: each column written once into the (B, m) array (a swept cable straight
        # from its override), the degrees converted in place (the same ufunc, the same bits)
        got = np.empty((leaves.size, m))
        for i, p in enumerate(paths):
            got[:, i] = leaves.get(p)  # (a swept cable: its override's own values)
        if degrees:
            np.deg2rad(got, out=got)
    return got


def _yaw(q, pre, j, numeric, leaves, modes, angles) -> None:
    """Yaw policy of multirotor j: ``radial``/``optimal``, or a fixed (possibly swept) angle."""
    yaw = q["yaw"]
    if isinstance(yaw, str):
        modes.append(yaw)
        if f"{pre}.yaw" in numeric:
            modes[-1] = "fixed"
            angles[:, j] = leaves.get(f"{pre}.yaw", degrees=True)
    else:
        modes.append("fixed")
        angles[:, j] = leaves.get(f"{pre}.yaw", degrees=True)


def _twin(
    data: dict, numeric: dict[str, NDArray], cq, cw, j: int, memo: dict | None = None
) -> int | None:
    """An earlier multirotor whose statics are the same as multirotor j's, or None.

    Twins have equal config entries (yaw aside, which does not enter the statics), carry
    cables on the same winches, and every swept value of one is the *same array* as the
    other's (a ``quadrotors[*]`` sweep): then their arrays are equal element by element.
    The earlier multirotors that pass the first two tests depend on the config alone: kept
    in ``memo`` (the config's template) when given.
    """
    alike = None if memo is None else memo.get(("alike", j))
    if alike is None:
        quads = data["quadrotors"]
        strip = {k: v for k, v in quads[j].items() if k != "yaw"}
        winches_j = [cw[i] for i, c in enumerate(cq) if c == j]
        alike = [
            jj
            for jj in range(j)
            if {k: v for k, v in quads[jj].items() if k != "yaw"} == strip
            and [cw[i] for i, c in enumerate(cq) if c == jj] == winches_j
        ]
        if memo is not None:
            memo["alike", j] = alike
    if not alike:
        return None
    pre = f"quadrotors[{j}]"
    mine = {k[len(pre) :]: v for k, v in numeric.items() if k.startswith(pre + ".")}
    for jj in alike:
        pj = f"quadrotors[{jj}]"
        theirs = {k[len(pj) :]: v for k, v in numeric.items() if k.startswith(pj + ".")}
        if theirs.keys() == mine.keys() and all(theirs[k] is mine[k] for k in mine):
            return jj
    return None


def _thrust_model(q: dict, pre: str, leaves: _Leaves, B: int, source: str) -> ThrustModel:
    """The propellers of multirotor ``pre`` (eqs. 29, 32): allocation matrix and bounds."""
    if q["layout"] == "custom":
        pos, spins = layout_geometry("custom", np.zeros(B), q["propellers"])
    else:
        pos, spins = layout_geometry(q["layout"], _compact(leaves.get(f"{pre}.arm_length")))
    fmin_j, fmax_j = leaves.get(f"{pre}.thrust_min"), leaves.get(f"{pre}.thrust_max")
    inverted = fmin_j > fmax_j
    if np.any(inverted):
        k = int(np.argmax(inverted))
        raise ConfigError(
            source,
            f"{pre}.thrust_min",
            f"a number <= thrust_max ({fmax_j[k]:g}) for every design",
            float(fmin_j[k]),
        )
    kappa = _compact(leaves.get(f"{pre}.km") / leaves.get(f"{pre}.kf"))
    alloc = allocation_matrix(pos, spins, kappa)
    return ThrustModel(
        np.broadcast_to(alloc, (B, *alloc.shape[-2:])),
        leaves.get(f"{pre}.thrust_min"),
        leaves.get(f"{pre}.thrust_max"),
    )


def is_whole(value: object, least: int) -> bool:
    """Whether ``value`` is an int (not a bool) of at least ``least``."""
    if not isinstance(value, int | np.integer) or isinstance(value, bool):
        return False
    return bool(value >= least)


def check_size(size: object, caller: str) -> None:
    """ConfigError unless ``size`` (the ``size=`` argument of ``caller``) is None or a
    positive whole number."""
    if not (size is None or is_whole(size, 1)):
        raise ConfigError(caller, "size", "a whole number of designs >= 1 (or None)", size)


def build_system(
    system: dict,
    overrides: Mapping[str, ArrayLike] | None = None,
    *,
    size: int | None = None,
    architecture: str | None = None,
    source: str = "<system>",
) -> SystemBatch:
    """Build a :class:`SystemBatch` from a system config and per-design overrides.

    Parameters
    ----------
    system : dict
        A system config (validated again here, so a plain dict from YAML works).
    overrides : mapping of str to array_like, optional
        Key path (``[*]`` allowed) → values along the design axis.  Numeric leaves take an
        array of shape ``(B,)`` (``(B, 3)`` for a vector leaf such as ``offset``); text or
        index leaves (``layout``, ``exit``, ``yaw: radial``) must be the same for the whole
        batch.
    size : int, optional
        Number of design points B, a whole number >= 1 (default: the overrides' length, or 1).
    architecture : {'acts', 'vacts'}, optional
        Overrides the config's ``architecture``.
    source : str
        Name used in error messages (the config file).

    The parts no override touches (broadcast views of leaves, untouched multirotors, their
    thrust models) are kept per config and batch size and shared by later batches of the
    same config: the arrays of a batch are read-only by contract (most are read-only views).
    """
    check_size(size, "build_system()")
    if isinstance(overrides, str) or not isinstance(overrides, Mapping | list | tuple | None):
        raise ConfigError(
            "build_system()", "overrides", "a mapping of key path to values ({path: array})",
            overrides,
        )  # fmt: skip
    data, key = _normalized(system, source)
    overrides = dict(overrides or {})
    if architecture is not None:
        overrides["architecture"] = architecture
    given = data
    for path in overrides:
        data = with_environment(data, path)
    # (the expansions are kept per config: not when an environment was added to it)
    config = key if data is given else None
    data, numeric, size = _split_overrides(data, overrides, size, source, config)
    if data is not given:  # text overrides were applied: validate the result again
        data, key = _normalized(data, source)
    _check_ranges(numeric, source)
    memo = _template(key, size)
    leaves = _Leaves(data, numeric, size, memo)
    B = size
    shared_touched = leaves.touched("gravity") or leaves.touched("tension_min")
    arch = data["architecture"]
    payload = data["payload"]
    ptype = payload["type"]
    dim = 3 if ptype == "point_mass" else 6
    g = leaves.get("gravity")
    tmin = leaves.get("tension_min")
    if ptype == "rigid_body":
        com = leaves.get("payload.com", (3,))
        inertia = leaves.get("payload.inertia", (3, 3))
        rpy = leaves.get("payload.orientation", (3,), degrees=True)
        R_p = memo.get("R_p") if not leaves.touched("payload.orientation") else None
        if R_p is None:
            R_p = np.broadcast_to(rpy_matrix(_lean(rpy)), (B, 3, 3))
            if not leaves.touched("payload.orientation"):
                memo["R_p"] = R_p
        n_att = len(payload["attachments"])
        att = leaves.get("payload.attachments", (n_att, 3))
    else:  # (read-only views: the same for every batch of this size)
        point = memo.get("point_mass")
        if point is None:
            point = memo["point_mass"] = (
                np.broadcast_to(np.zeros(3), (B, 3)),
                np.broadcast_to(np.zeros((3, 3)), (B, 3, 3)),
                np.broadcast_to(np.eye(3), (B, 3, 3)),
                np.broadcast_to(np.zeros((1, 3)), (B, 1, 3)),
            )
        com, inertia, R_p, att = point
    cables = data["cables"]
    m = len(cables)
    az = _per_cable(leaves, m, "azimuth", True)
    inc = _per_cable(leaves, m, "inclination", True)
    length = _per_cable(leaves, m, "length", False)
    cq = tuple(int(c["quadrotor"]) for c in cables)
    cw = tuple(None if c.get("winch") is None else int(c["winch"]) for c in cables)
    ca = tuple(int(c.get("attachment", 0)) for c in cables)

    multirotors: list[MultirotorStatics] = []
    yaw_modes: list[str] = []
    yaw_angles = np.zeros((B, len(data["quadrotors"])))
    mq_all = np.zeros((B, len(data["quadrotors"])))
    mj_all = np.zeros((B, len(data["quadrotors"])))
    for j, q in enumerate(data["quadrotors"]):
        pre = f"quadrotors[{j}]"
        twin = _twin(data, numeric, cq, cw, j, memo)
        if twin is not None:  # the same multirotor as an earlier one: share its arrays
            multirotors.append(multirotors[twin])
            _yaw(q, pre, j, numeric, leaves, yaw_modes, yaw_angles)
            mq_all[:, j] = mq_all[:, twin]
            mj_all[:, j] = mj_all[:, twin]
            continue
        mq = leaves.get(f"{pre}.mass")
        reuse = not (shared_touched or leaves.touched(pre))
        if reuse and ("statics", j) in memo:  # no override touches it: the same as before
            ms = memo["statics", j]
            multirotors.append(ms)
            _yaw(q, pre, j, numeric, leaves, yaw_modes, yaw_angles)
            mq_all[:, j] = mq
            mj_all[:, j] = ms.mass
            continue
        com_q = leaves.get(f"{pre}.com", (3,))
        thrust_keys = ("layout", "propellers", "arm_length", "km", "kf", "thrust_min", "thrust_max")
        thrust_reuse = not any(leaves.touched(f"{pre}.{k}") for k in thrust_keys)
        if thrust_reuse and ("thrust", j) in memo:
            thrust = memo["thrust", j]
        else:
            thrust = _thrust_model(q, pre, leaves, B, source)
            if thrust_reuse:
                memo["thrust", j] = thrust
        mine = [i for i, c in enumerate(cq) if c == j]
        exits = []
        if arch == "acts":
            mass = mq
            x_G = com_q
        else:
            # computed on one element where every design has the same values (_lean): the
            # same numbers, broadcast
            mass = _lean(mq)
            moment = mass[:, None] * _lean(com_q)
            for i in mine:
                w = cw[i] or 0
                wm = _lean(leaves.get(f"{pre}.winches[{w}].mass"))
                mass = mass + wm
                offset = _lean(leaves.get(f"{pre}.winches[{w}].offset", (3,)))
                moment = moment + wm[:, None] * offset
            x_G = np.broadcast_to(moment / mass[:, None], (B, 3))
            mass = np.broadcast_to(mass, (B,))
        for i in mine:
            if arch == "acts":
                exits.append(
                    CableExit(
                        "com",
                        x_G,
                        np.zeros((B, 3)),
                        np.broadcast_to(np.eye(3), (B, 3, 3)),
                        np.zeros(B),
                        np.zeros(B),
                        np.ones(B),
                        np.full(B, np.inf),
                    )
                )
                continue
            w = cw[i] or 0
            wp = f"{pre}.winches[{w}]"
            spec = q["winches"][w]
            exits.append(
                CableExit(
                    kind=spec["exit"],
                    point=leaves.get(f"{wp}.guide_point", (3,)),
                    offset=leaves.get(f"{wp}.offset", (3,)),
                    R_w=np.broadcast_to(
                        winch_rotation(_compact(leaves.get(f"{wp}.rot_z", degrees=True))),
                        (B, 3, 3),
                    ),
                    drum_radius=leaves.get(f"{wp}.drum_radius"),
                    exit_offset=leaves.get(f"{wp}.exit_offset"),
                    wind=leaves.get(f"{wp}.wind"),
                    torque_max=leaves.get(f"{wp}.torque_max"),
                )
            )
        ms = MultirotorStatics(
            mass=mass, x_G=x_G, gravity=g, thrust=thrust, exits=exits, tension_min=tmin
        )
        if reuse:
            memo["statics", j] = ms
        multirotors.append(ms)
        _yaw(q, pre, j, numeric, leaves, yaw_modes, yaw_angles)
        mq_all[:, j] = mq
        mj_all[:, j] = mass

    env = _environment(data, numeric, leaves, cq, cw, source)
    ext = data["task"]["external_wrench"]  # a box (d, 2) or vertices (V, d): see wrench.py
    ext_arr = None
    if ext is not None:
        ext_arr = leaves.get("task.external_wrench", np.shape(ext))
    return SystemBatch(
        size=B,
        architecture=arch,
        payload_type=ptype,
        dim=dim,
        gravity=g,
        payload_mass=leaves.get("payload.mass"),
        payload_com=com,
        payload_inertia=inertia,
        payload_rotation=R_p,
        attachments=att,
        tension_min=tmin,
        moment_scale=leaves.get("moment_scale"),
        azimuth=az,
        inclination=inc,
        length=length,
        cable_quadrotor=cq,
        cable_winch=cw,
        cable_attachment=ca,
        quadrotor_mass=mq_all,
        multirotor_mass=mj_all,
        multirotors=tuple(multirotors),
        yaw_mode=tuple(yaw_modes),
        yaw_angle=yaw_angles,
        external=ext_arr,
        **env,
    )


def _environment(
    data: dict, numeric: dict[str, NDArray], leaves: _Leaves, cq: tuple, cw: tuple, source: str
) -> dict[str, Any]:
    """The environment arrays of :class:`SystemBatch` (SPEC §5): an absent environment is
    :data:`~vacts_design.config.schema.DEFAULT_ENVIRONMENT` (free space).

    When no override touches a leaf they are made of, they are the same for every batch of
    this config and size: made once, read-only, and kept with the untouched leaves."""
    quads = data["quadrotors"]
    paths = ["environment"]
    for j in range(len(quads)):
        paths += [f"quadrotors[{j}].radius", f"quadrotors[{j}].arm_length"]
    paths += [f"quadrotors[{cq[i]}].winches[{cw[i] or 0}].length_range" for i in range(len(cq))]
    if any(leaves.touched(p) for p in paths):
        return _environment_arrays(data, numeric, leaves, cq, cw, source)
    env = leaves.memo.get("environment")
    if env is None:
        env = _environment_arrays(data, numeric, leaves, cq, cw, source)
        for v in env.values():
            if isinstance(v, np.ndarray) and v.flags.writeable:
                v.flags.writeable = False
        leaves.memo["environment"] = env
    return dict(env)


def _environment_arrays(
    data: dict, numeric: dict[str, NDArray], leaves: _Leaves, cq: tuple, cw: tuple, source: str
) -> dict[str, Any]:
    """The arrays of :func:`_environment`, computed; walls that overrides set must keep
    lower < upper in every design, as the config's must (ConfigError naming the first)."""
    B = leaves.size
    env = data["environment"]
    has = env is not None
    if not has:
        env = default_environment()
        pos = np.broadcast_to(np.asarray(env["payload_position"], float), (B, 3))
        clearance = np.broadcast_to(np.float64(env["clearance"]), (B,))
    else:
        pos = leaves.get("environment.payload_position", (3,))
        clearance = leaves.get("environment.clearance")
    bounds = np.empty((B, 3, 2))
    for a, ax in enumerate("xyz"):
        path = f"environment.bounds.{ax}"
        pair = env["bounds"][ax]
        bounds[:, a, 0] = -np.inf if pair[0] is None else pair[0]
        bounds[:, a, 1] = np.inf if pair[1] is None else pair[1]
        if path in numeric:
            bounds[:, a, :] = np.broadcast_to(numeric[path].reshape(-1, 2), (B, 2))
        for k in range(2):
            if f"{path}[{k}]" in numeric:
                bounds[:, a, k] = np.broadcast_to(numeric[f"{path}[{k}]"], (B,))
        if path in numeric or f"{path}[0]" in numeric or f"{path}[1]" in numeric:
            bad = np.flatnonzero(~(bounds[:, a, 0] < bounds[:, a, 1]))
            if bad.size:
                lo, hi = (float(v) for v in bounds[bad[0], a])
                raise ConfigError(
                    source,
                    path,
                    "[lower, upper] with lower < upper" + (" in every design" if B > 1 else ""),
                    [None if math.isinf(lo) else lo, None if math.isinf(hi) else hi],
                )
    quads = data["quadrotors"]
    radius = np.empty((B, len(quads)))
    for j, q in enumerate(quads):
        pre = f"quadrotors[{j}]"
        if q["radius"] is not None or f"{pre}.radius" in numeric:
            radius[:, j] = leaves.get(f"{pre}.radius")
        elif q["layout"] == "custom":
            reach = max(float(np.hypot(*p["position"][:2])) for p in q["propellers"])
            radius[:, j] = reach + PROPELLER_RADIUS
        else:
            radius[:, j] = leaves.get(f"{pre}.arm_length") + PROPELLER_RADIUS
    m = len(cq)
    length_range = np.empty((B, m, 2))
    length_range[..., 0] = 0.0
    length_range[..., 1] = np.inf
    if data["architecture"] == "vacts":
        for i in range(m):
            wp = f"quadrotors[{cq[i]}].winches[{cw[i] or 0}].length_range"
            length_range[:, i, :] = leaves.get(wp, (2,))
    return {
        "payload_position": pos,
        "bounds": bounds,
        "clearance": clearance,
        "radius": radius,
        "length_range": length_range,
        "has_environment": has,
    }
