"""
Belief grids and selective observations <-> sensor_msgs/PointCloud2.

The layouts are defined in ``msg_defs/belief_grid.yaml`` and
``msg_defs/observation.yaml``; this module reads them and builds its field
lists from them, so the YAML files are the single description of the wire
format. No rclpy import.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ..core.belief import BeliefGrid, PoseGrid
from ..core.errors import BeliefError
from ..core.generalization import SelectiveObservation
from ..paths import load_yaml, msg_def_path
from .pointcloud import (
    DEFAULT_MAX_POINTS,
    PointCloudError,
    cloud_from_columns,
    create_cloud,
    packed_fields,
    read_cloud,
    structured_dtype,
)


class GridMessageError(ValueError):
    """A belief-grid or observation message that cannot be used (the text says why)."""


@lru_cache(maxsize=None)
def _layout(name: str) -> dict:
    return load_yaml(msg_def_path(name))


def _fields(entries) -> list[tuple[str, str, int]]:
    return [(e["name"], e["datatype"], 1) for e in entries]


def grid_fields(bimanual: bool) -> list[tuple[str, str, int]]:
    spec = _layout("belief_grid.yaml")["fields"]
    return _fields(spec["unimanual"]) + (_fields(spec["second_hand"]) if bimanual else [])


def observation_fields(
    bimanual: bool = False, optional: bool = False
) -> list[tuple[str, str, int]]:
    spec = _layout("observation.yaml")["fields"]
    out = _fields(spec["required"])
    if optional:
        out += _fields(spec["optional"])
    if bimanual:
        out += _fields(spec["second_hand"])
    return out


def _pose_names(suffix: str = ""):
    return [c + suffix for c in ("x", "y", "z")], [c + suffix for c in ("qx", "qy", "qz", "qw")]


class GridMessage(NamedTuple):
    grid: BeliefGrid
    pose_index: np.ndarray  # (N,) or (N, 2) scene pose indices


def grid_to_msg(grid: BeliefGrid, pose_index=None, *, frame_id: str = "world", stamp=None):
    """
    Return a PointCloud2 of a belief grid in the layout of msg_defs/belief_grid.yaml.

    The grid's arrays are packed straight into the message data
    (:func:`~.pointcloud.cloud_from_columns`), without a structured array in
    between: the node publishes every changed grid after each observation, so
    this is on the path whose latency the pilot sees. ``pose_index`` is (N,)
    or (N, E); a single column is used for both hands of a bimanual grid.
    """
    e_count = grid.poses.n_effectors
    if e_count not in (1, 2):
        raise GridMessageError(
            f"only uni- and bimanual grids have a message layout, not {e_count}"
        )
    n = len(grid)
    idx = np.arange(n) if pose_index is None else np.asarray(pose_index)
    idx = (
        idx.reshape(n, -1) if n else idx.reshape(0, idx.shape[1] if idx.ndim == 2 else 1)
    )  # (0, -1) is ambiguous
    columns = {
        "belief": grid.belief,
        "disbelief": grid.disbelief,
        "uncertainty": grid.uncertainty,
        "primitive_id": grid.poses.primitive_ids,
    }
    for e, suffix in enumerate(["", "2"][:e_count]):
        pos_names, q_names = _pose_names(suffix)
        for i, name in enumerate(pos_names):
            columns[name] = grid.poses.positions[:, e, i]
        for i, name in enumerate(q_names):
            columns[name] = grid.poses.quaternions[:, e, i]
        columns["pose_index" + suffix] = idx[:, min(e, idx.shape[1] - 1)]
    return cloud_from_columns(
        columns, grid_fields(e_count == 2), (n,), frame_id=frame_id, stamp=stamp, is_dense=True
    )


def msg_to_grid(msg, *, max_points: int = DEFAULT_MAX_POINTS) -> GridMessage:
    """
    Parse and validate a belief-grid PointCloud2.

    raise :class:`GridMessageError` on any problem.
    """
    layout = _layout("belief_grid.yaml")
    try:
        names = {f.name for f in msg.fields}
        if "x" not in names and {"belief", "disbelief"} <= names:
            raise GridMessageError(
                "belief grid: a compact layout-2 message (masses without poses, "
                "msg_defs/compact_grid.yaml): read it with ros_msgs.compact or "
                "nodes.belief_client.BeliefSubscriber"
            )
        bimanual = "x2" in names
        fields = grid_fields(bimanual)
        arr = read_cloud(
            msg, required={n: dt for n, dt, _ in fields}, max_points=max_points
        ).reshape(-1)
    except (PointCloudError, AttributeError, TypeError) as exc:
        raise GridMessageError(f"belief grid: {exc}") from None
    n = len(arr)
    e_count = 2 if bimanual else 1
    pos = np.empty((n, e_count, 3))
    q = np.empty((n, e_count, 4))
    idx = np.empty((n, e_count), dtype=np.int64)
    for e, suffix in enumerate(["", "2"][:e_count]):
        pos_names, q_names = _pose_names(suffix)
        for i, name in enumerate(pos_names):
            pos[:, e, i] = arr[name]
        for i, name in enumerate(q_names):
            q[:, e, i] = arr[name]
        idx[:, e] = arr["pose_index" + suffix]
    tol = float(layout["reading"]["quaternion_tolerance"])
    norm = np.linalg.norm(q, axis=-1)
    bad = ~np.isfinite(norm) | (np.abs(norm - 1.0) > tol)
    if np.any(bad):
        raise GridMessageError(
            f"belief grid: {int(bad.sum())} quaternion(s) are not unit length within {tol:g}"
        )
    try:
        poses = PoseGrid.create(pos, q / norm[..., None], arr["primitive_id"].astype(np.int32))
        grid = BeliefGrid(
            poses,
            arr["belief"].astype(np.float64),
            arr["disbelief"].astype(np.float64),
            arr["uncertainty"].astype(np.float64),
        )
    except BeliefError as exc:
        raise GridMessageError(f"belief grid: {exc}") from None
    return GridMessage(grid, idx if bimanual else idx[:, 0])


def observations_to_msg(observations, *, frame_id: str = "world", stamp=None):
    """
    Build a PointCloud2 of selective observations, with sigma fields.

    Its layout is msg_defs/observation.yaml.
    """
    obs = list(observations)
    if not obs:
        raise GridMessageError("no observations to send")
    e_count = obs[0].positions.shape[0]
    if any(o.positions.shape[0] != e_count for o in obs):
        raise GridMessageError(
            "observations in one message must have the same number of end effectors"
        )
    fields = observation_fields(bimanual=e_count == 2, optional=True)
    arr = np.zeros(len(obs), dtype=structured_dtype(packed_fields(fields)))
    for j, o in enumerate(obs):
        for e, suffix in enumerate(["", "2"][:e_count]):
            pos_names, q_names = _pose_names(suffix)
            for i, name in enumerate(pos_names):
                arr[name][j] = o.positions[e, i]
            for i, name in enumerate(q_names):
                arr[name][j] = o.quaternions[e, i]
        arr["belief"][j] = o.belief
        arr["disbelief"][j] = o.disbelief
        arr["uncertainty"][j] = 1.0 - o.belief - o.disbelief
        arr["eta"][j] = o.eta
        arr["sigma_pos"][j] = o.sigma_pos
        arr["sigma_rot"][j] = o.sigma_rot
        arr["primitive_id"][j] = o.primitive_id
    return create_cloud(arr, fields, frame_id=frame_id, stamp=stamp, is_dense=True)


def msg_to_observations(
    msg,
    *,
    sigma_pos: float,
    sigma_rot: float,
    max_points: int = 10_000,
    effectors: int | None = None,
) -> list[SelectiveObservation]:
    """
    Parse selective observations; ``sigma_*`` are the defaults for messages without those fields.

    All observations of a message are validated before any is returned, so a
    message is accepted or rejected as a whole.
    """
    try:
        names = {f.name for f in msg.fields}
        bimanual = "x2" in names
        arr = _canonical_observations(msg, bimanual, max_points)
        if arr is None:  # any other field layout: the general reader with every check
            required = observation_fields(bimanual=bimanual)
            arr = read_cloud(
                msg, required={n: dt for n, dt, _ in required}, max_points=max_points
            ).reshape(-1)
    except (PointCloudError, AttributeError, TypeError) as exc:
        raise GridMessageError(f"observation: {exc}") from None
    if len(arr) == 0:
        raise GridMessageError("observation: the message holds no observation")
    e_count = 2 if bimanual else 1
    if effectors is not None and e_count != effectors:
        raise GridMessageError(
            f"observation: has {e_count} reference pose(s) per point, the affordance needs"
            f" {effectors}"
        )
    optional = {
        n: dt for n, dt, _ in observation_fields(optional=True)[len(observation_fields()):]
    }
    for n, dt in optional.items():
        if n in names and arr.dtype[n] != np.dtype(dt).newbyteorder("<"):
            raise GridMessageError(f"observation: optional field {n!r} must be {dt}")
    fast = _observations_at_once(arr, names, e_count, sigma_pos, sigma_rot)
    if fast is not None:
        return fast
    out = []  # some row is invalid: row by row, so the error names the row and the problem
    for j in range(len(arr)):
        row = arr[j]
        pos = np.array(
            [[row[n] for n in _pose_names(s)[0]] for s in ["", "2"][:e_count]], dtype=np.float64
        )
        q = np.array(
            [[row[n] for n in _pose_names(s)[1]] for s in ["", "2"][:e_count]], dtype=np.float64
        )
        sp = float(row["sigma_pos"]) if "sigma_pos" in names else sigma_pos
        sr = float(row["sigma_rot"]) if "sigma_rot" in names else sigma_rot
        pid = int(row["primitive_id"]) if "primitive_id" in names else -1
        try:
            out.append(
                SelectiveObservation.create(
                    pos,
                    q,
                    float(row["belief"]),
                    float(row["disbelief"]),
                    float(row["eta"]),
                    sp,
                    sr,
                    uncertainty=float(row["uncertainty"]),
                    primitive_id=pid,
                )
            )
        except BeliefError as exc:
            raise GridMessageError(f"observation {j}: {exc}") from None
    return out


@lru_cache(maxsize=None)
def _canonical_layout(bimanual: bool, with_primitive: bool = True):
    """
    (field signature, dtype) of the layout observations_to_msg writes (all fields, packed).

    without ``with_primitive`` the layout it wrote before observations carried their primitive.
    """
    fields = [
        f
        for f in observation_fields(bimanual=bimanual, optional=True)
        if with_primitive or f[0] != "primitive_id"
    ]
    specs = packed_fields(fields)
    return tuple((f.name, f.offset, f.datatype, f.count) for f in specs), structured_dtype(specs)


def _canonical_observations(msg, bimanual: bool, max_points: int):
    """
    Return the rows of a message in exactly the layout observations_to_msg writes, else None.

    That layout, or the one it wrote before the primitive_id field; None for any other layout. The
    rows are read without the general checks (which cost more than the fusion of one observation).
    """
    got = tuple((f.name, f.offset, f.datatype, f.count) for f in msg.fields)
    for with_primitive in (True, False):
        signature, dtype = _canonical_layout(bimanual, with_primitive)
        if got == signature:
            break
    else:
        return None
    n = int(msg.height) * int(msg.width)
    if (
        msg.is_bigendian
        or int(msg.height) != 1
        or int(msg.point_step) != dtype.itemsize
        or int(msg.row_step) != n * dtype.itemsize
        or n > max_points
        or len(msg.data) != n * dtype.itemsize
    ):
        return None  # let the general reader name the problem
    return np.frombuffer(msg.data, dtype=dtype, count=n)


def _observations_at_once(arr, names, e_count: int, sigma_pos: float, sigma_rot: float):
    """
    All rows validated with array operations and built without per-row checks.

    None if any row fails.

    The same checks as :meth:`SelectiveObservation.create` (finite positions,
    unit quaternions, masses in [0, 1] summing to one, eta in [0, 1], positive
    sigma_pos, sigma_rot in (0, 2 pi)) and the same values (masses clipped as
    ``validate_masses`` clips them); a failing message is parsed again row by
    row, whose error names the row.
    """
    from ..core import quaternion as quat
    from ..core.belief import validate_masses

    n = len(arr)
    suffixes = ["", "2"][:e_count]
    pos = np.stack(
        [
            np.stack([arr[c].astype(np.float64) for c in _pose_names(s)[0]], axis=-1)
            for s in suffixes
        ],
        axis=1,
    )
    q = np.stack(
        [
            np.stack([arr[c].astype(np.float64) for c in _pose_names(s)[1]], axis=-1)
            for s in suffixes
        ],
        axis=1,
    )
    sp = (
        arr["sigma_pos"].astype(np.float64)
        if "sigma_pos" in names
        else np.full(n, float(sigma_pos))
    )
    sr = (
        arr["sigma_rot"].astype(np.float64)
        if "sigma_rot" in names
        else np.full(n, float(sigma_rot))
    )
    eta = arr["eta"].astype(np.float64)
    pid = (
        arr["primitive_id"].astype(np.int64)
        if "primitive_id" in names
        else np.full(n, -1, dtype=np.int64)
    )
    try:
        if not np.all(np.isfinite(pos)):
            return None
        quat.check_unit(q)
        m = validate_masses(arr["belief"], arr["disbelief"], arr["uncertainty"])
    except BeliefError:
        return None
    ok = (
        np.isfinite(eta)
        & (eta >= 0.0)
        & (eta <= 1.0)
        & np.isfinite(sp)
        & (sp > 0)
        & np.isfinite(sr)
        & (sr > 0)
        & (sr < 2 * np.pi)
        & (pid >= -1)
    )
    if not np.all(ok):
        return None
    b, d = m.belief.tolist(), m.disbelief.tolist()
    eta_l, sp_l, sr_l, pid_l = eta.tolist(), sp.tolist(), sr.tolist(), pid.tolist()
    return [
        SelectiveObservation(pos[j], q[j], b[j], d[j], eta_l[j], sp_l[j], sr_l[j], pid_l[j])
        for j in range(n)
    ]
