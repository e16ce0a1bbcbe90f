"""
The pilot's console without ROS: what the ``pilot_console`` node translates and checks.

* Graph -> Foxglove schemas: a belief grid becomes a ``foxglove.PointCloud``
  coloured by the Fig. 6 mapping (:func:`belief_points`, :func:`belief_cloud`),
  a camera cloud a plain ``foxglove.PointCloud`` (:func:`camera_cloud`), the
  primitives a ``foxglove.SceneUpdate`` (:func:`scene_update`), an executor
  status a ``diagnostic_msgs/msg/DiagnosticArray`` as JSON (:func:`diagnostics_json`).
* Client -> graph: a message a client published on one of the console's
  topics becomes a typed command (:class:`ValidateRequest`, :class:`Evidence`,
  :class:`ExecutorCommand`) or a :class:`Rejection` that says why
  (:func:`parse_client_message`). Nothing a client sends raises.
* Who may connect: :func:`is_loopback`, :func:`load_token`, :func:`token_ok`.

Imports numpy, the belief core and ``foxglove.messages`` (the foxglove-sdk
wheel); never rclpy.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import math
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.belief import BeliefGrid
from ..core.color import belief_colors
from ..core.errors import BeliefError
from ..core.generalization import SelectiveObservation
from ..paths import load_yaml, msg_def_path

# --- topics a client may publish on (JSON) ------------------------------------------------------

VALIDATE_SUFFIX = "/validate"
OBSERVATION_SUFFIX = "/observation"
EXECUTOR_TOPIC = "/pilot/executor"
EXECUTOR_COMMANDS = ("trigger", "pause", "resume", "stop")
EVIDENCE = {"a+": (1.0, 0.0), "a-": (0.0, 1.0)}
QUATERNION_TOLERANCE = 1e-3  # as msg_defs/belief_grid.yaml: closer to unit length is renormalized
FRAMES = ("", "world")  # poses are in the world frame (there is no tf here)
MAX_MESSAGE_BYTES = 65536

# JSON schemas advertised to clients (Foxglove's Publish panel and the page use them).
POSE_STAMPED_SCHEMA = "geometry_msgs/msg/PoseStamped"
EVIDENCE_SCHEMA = "affordance_ros/PilotEvidence"
EXECUTOR_SCHEMA = "affordance_ros/ExecutorCommand"
SUMMARY_SCHEMA = "affordance_ros/PilotSummary"
PRIMITIVES_SCHEMA = "affordance_ros/PilotPrimitives"
DIAGNOSTICS_SCHEMA = "diagnostic_msgs/msg/DiagnosticArray"


@dataclass(frozen=True)
class ValidateRequest:
    """
    Ask the executor to validate this pose.

    It becomes a geometry_msgs/PoseStamped on /affordances/<a>/validate.
    """

    affordance: str
    position: tuple  # (x, y, z) metres, world frame
    quaternion: tuple  # (x, y, z, w), unit

    @property
    def topic(self) -> str:
        return f"/affordances/{self.affordance}{VALIDATE_SUFFIX}"


@dataclass(frozen=True)
class Evidence:
    """
    The pilot's statement a+ / a- with a certainty.

    It becomes an observation on /affordances/<a>/observation.
    """

    affordance: str
    observation: SelectiveObservation
    primitive_id: int | None = None

    @property
    def topic(self) -> str:
        return f"/affordances/{self.affordance}{OBSERVATION_SUFFIX}"


@dataclass(frozen=True)
class ExecutorCommand:
    """trigger | pause | resume | stop: a call of the executor's services."""

    command: str

    @property
    def service(self) -> tuple[str, object]:
        """
        (service suffix, request argument).

        Pause and resume are ~/pause with data true / false.
        """
        return {
            "trigger": ("trigger", None),
            "stop": ("stop", None),
            "pause": ("pause", True),
            "resume": ("pause", False),
        }[self.command]


@dataclass(frozen=True)
class Rejection:
    """A client message that was not acted on, and why (the text never echoes the message)."""

    reason: str


@dataclass(frozen=True)
class EvidenceLimits:
    """What a pilot's statement may say, and the spread it gets when it does not say."""

    sigma_pos: float = 0.05  # metres
    sigma_rot: float = math.pi / 4  # radians
    max_sigma_pos: float = 2.0
    min_eta: float = 0.0  # eta must be > min_eta ...
    max_eta: float = 1.0  # ... and <= max_eta


# --- client messages -----------------------------------------------------------------------------


class _Bad(Exception):
    pass


def _number(obj, key: str, where: str) -> float:
    if not isinstance(obj, dict) or key not in obj:
        raise _Bad(f"{where}.{key} is missing")
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _Bad(f"{where}.{key} must be a number")
    v = float(v)
    if not math.isfinite(v):
        raise _Bad(f"{where}.{key} is not finite")
    return v


def _pose(obj, where: str) -> tuple[tuple, tuple]:
    if not isinstance(obj, dict):
        raise _Bad(f"{where} must be an object with position and orientation")
    pos = tuple(_number(obj.get("position"), k, f"{where}.position") for k in "xyz")
    q = np.array([_number(obj.get("orientation"), k, f"{where}.orientation") for k in "xyzw"])
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise _Bad(f"{where}.orientation is not a unit quaternion (norm {norm:.4g})")
    return pos, tuple(float(v) for v in q / norm)


def _frame(msg: dict) -> None:
    header = msg.get("header", {})
    if not isinstance(header, dict):
        raise _Bad("header must be an object")
    frame = header.get("frame_id", "")
    if frame not in FRAMES:
        raise _Bad(f"frame_id must be 'world' (there is no tf here), got {str(frame)[:40]!r}")


def _affordance(topic: str, suffix: str, known) -> str:
    name = topic[len("/affordances/"):-len(suffix)]
    if name not in known:
        raise _Bad(f"unknown affordance {name[:60]!r} (known: {', '.join(sorted(known))})")
    return name


def parse_client_message(
    topic: str,
    data: bytes,
    affordances,
    *,
    encoding: str = "json",
    limits: EvidenceLimits = EvidenceLimits(),
    primitives: dict | None = None,
    max_bytes: int = MAX_MESSAGE_BYTES,
):
    """
    Return a client's message on ``topic`` -> a command, or a :class:`Rejection` (never raises).

    ``affordances`` are the names a pilot may address (the unimanual ones of the
    hierarchy); ``primitives`` maps primitive ids to primitives, for evidence
    given on a primitive instead of a pose.
    """
    try:
        if encoding != "json":
            raise _Bad(f"encoding {str(encoding)[:20]!r} is not supported (only json)")
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise _Bad("message data must be bytes")
        if len(data) > max_bytes:
            raise _Bad(f"message of {len(data)} bytes is larger than {max_bytes}")
        try:
            msg = json.loads(bytes(data).decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise _Bad("message is not valid JSON") from None
        if not isinstance(msg, dict):
            raise _Bad("message must be a JSON object")
        if topic == EXECUTOR_TOPIC:
            cmd = msg.get("command")
            if not isinstance(cmd, str) or cmd not in EXECUTOR_COMMANDS:
                raise _Bad(f"command must be one of {', '.join(EXECUTOR_COMMANDS)}")
            return ExecutorCommand(cmd)
        if not isinstance(topic, str) or not topic.startswith("/affordances/"):
            raise _Bad(f"clients may not publish on {str(topic)[:80]!r}")
        if topic.endswith(VALIDATE_SUFFIX):
            name = _affordance(topic, VALIDATE_SUFFIX, affordances)
            _frame(msg)
            pos, q = _pose(msg.get("pose"), "pose")
            return ValidateRequest(name, pos, q)
        if topic.endswith(OBSERVATION_SUFFIX):
            name = _affordance(topic, OBSERVATION_SUFFIX, affordances)
            return _evidence(name, msg, limits, primitives or {})
        raise _Bad(f"clients may not publish on {topic[:80]!r}")
    except _Bad as exc:
        return Rejection(str(exc))


def _evidence(name: str, msg: dict, limits: EvidenceLimits, primitives: dict) -> Evidence:
    kind = msg.get("evidence")
    if not isinstance(kind, str) or kind not in EVIDENCE:
        raise _Bad("evidence must be 'a+' or 'a-'")
    eta = _number(msg, "eta", "evidence")
    if not (limits.min_eta < eta <= limits.max_eta):
        raise _Bad(f"eta must lie in ({limits.min_eta:g}, {limits.max_eta:g}], got {eta:g}")
    sigma_pos = _number(msg, "sigma_pos", "evidence") if "sigma_pos" in msg else None
    sigma_rot = _number(msg, "sigma_rot", "evidence") if "sigma_rot" in msg else limits.sigma_rot
    if sigma_pos is not None and not (0.0 < sigma_pos <= limits.max_sigma_pos):
        raise _Bad(f"sigma_pos must lie in (0, {limits.max_sigma_pos:g}] metres")
    if not (0.0 < sigma_rot < 2.0 * math.pi):
        raise _Bad("sigma_rot must lie in (0, 2 pi) radians")
    pid = None
    if "primitive_id" in msg:
        raw = msg["primitive_id"]
        if isinstance(raw, bool) or not isinstance(raw, int) or raw not in primitives:
            raise _Bad("primitive_id is not one of the current primitives")
        pid = int(raw)
    if "pose" in msg:  # a pose, on the primitive it names if it names one
        _frame(msg)
        pos, q = _pose(msg["pose"], "pose")
    elif pid is not None:
        pos, radius = primitive_centre(primitives[pid])
        q = (0.0, 0.0, 0.0, 1.0)
        if sigma_pos is None:  # the statement covers the primitive
            sigma_pos = float(min(max(radius, limits.sigma_pos), limits.max_sigma_pos))
    else:
        raise _Bad("evidence needs a pose or a primitive_id")
    b, d = EVIDENCE[kind]
    try:
        obs = SelectiveObservation.create(
            positions=list(pos),
            quaternions=list(q),
            belief=b,
            disbelief=d,
            eta=eta,
            sigma_pos=sigma_pos if sigma_pos is not None else limits.sigma_pos,
            sigma_rot=sigma_rot,
            primitive_id=-1 if pid is None else pid,
        )
    except BeliefError as exc:
        raise _Bad(str(exc)) from None
    return Evidence(name, obs, pid)


def primitive_centre(prim) -> tuple[tuple, float]:
    """Centre of a primitive and the radius of a ball around it that holds it (metres)."""
    if prim.kind == "plane":
        poly = np.asarray(prim.polygon, dtype=np.float64)
        c = poly.mean(axis=0)
        return tuple(float(v) for v in c), float(np.max(np.linalg.norm(poly - c, axis=1)))
    c = np.asarray(prim.center, dtype=np.float64)
    r = (
        float(prim.radius)
        if prim.kind == "sphere"
        else math.hypot(float(prim.radius), 0.5 * float(prim.height))
    )
    return tuple(float(v) for v in c), r


def request_json(req: ValidateRequest) -> dict:
    """Return the JSON form of a validate request (what a client sends; the inverse of parsing)."""
    return {
        "header": {"frame_id": "world"},
        "pose": {
            "position": dict(zip("xyz", req.position)),
            "orientation": dict(zip("xyzw", req.quaternion)),
        },
    }


# --- who may connect -----------------------------------------------------------------------------


def is_loopback(host: str) -> bool:
    """
    Return True for localhost and loopback addresses.

    Every other host (0.0.0.0 included) needs a token.
    """
    if host in ("localhost", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class TokenError(ValueError):
    """No usable token where one is required (the text never contains the token)."""


def load_token(token: str, token_file: str, host: str) -> str:
    """
    Return the token required from clients ('' = none). A file wins over the parameter.

    Bound to a non-loopback host, a token of at least 16 characters is required.
    """
    if token_file:
        try:
            token = Path(token_file).read_text().strip()
        except OSError as exc:
            raise TokenError(f"token_file cannot be read ({exc.strerror})") from None
    token = token.strip()
    if token and (len(token) < 16 or any(c.isspace() for c in token)):
        raise TokenError("the token must be at least 16 characters without white space")
    if not token and not is_loopback(host):
        raise TokenError(
            f"bound to {host}, which is not a loopback address: a token (token or token_file) is"
            " required"
        )
    return token


def presented_token(path: str, headers=None) -> str | None:
    """
    Return the token a client presents.

    ``?token=...`` in the URL, or ``Authorization: Bearer ...``.
    """
    query = urllib.parse.urlsplit(path).query
    values = urllib.parse.parse_qs(query).get("token")
    if values:
        return values[0]
    auth = headers.get("Authorization", "") if headers is not None else ""
    if auth.startswith("Bearer "):
        return auth[len("Bearer "):].strip()
    return None


def token_ok(expected: str, presented: str | None) -> bool:
    """No token configured: anyone (loopback only). Else a constant-time comparison."""
    if not expected:
        return True
    if presented is None:
        return False
    return hmac.compare_digest(expected.encode("utf-8"), presented.encode("utf-8"))


# --- graph -> Foxglove ---------------------------------------------------------------------------

BELIEF_DTYPE = np.dtype([
    ("x", "<f4"),
    ("y", "<f4"),
    ("z", "<f4"),
    ("red", "u1"),
    ("green", "u1"),
    ("blue", "u1"),
    ("alpha", "u1"),
    ("belief", "<f4"),
    ("disbelief", "<f4"),
    ("uncertainty", "<f4"),
    ("primitive_id", "<i4"),
    ("qx", "<f4"),
    ("qy", "<f4"),
    ("qz", "<f4"),
    ("qw", "<f4"),
])
XYZ_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])


def belief_points(grid: BeliefGrid) -> np.ndarray:
    """
    Return one packed point per pose, Fig. 6 colours as uint8.

    The point is the first hand's position of a pose pair.
    """
    n = len(grid)
    out = np.empty(n, dtype=BELIEF_DTYPE)
    pos = grid.poses.positions[:, 0, :]
    out["x"], out["y"], out["z"] = pos[:, 0], pos[:, 1], pos[:, 2]
    if n:
        rgb = np.rint(belief_colors(grid.masses) * 255.0).astype(np.uint8)
        out["red"], out["green"], out["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    out["alpha"] = 255
    out["belief"], out["disbelief"], out["uncertainty"] = (
        grid.belief,
        grid.disbelief,
        grid.uncertainty,
    )
    out["primitive_id"] = grid.poses.primitive_ids
    q = grid.poses.quaternions[:, 0, :]
    out["qx"], out["qy"], out["qz"], out["qw"] = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return out


def _fields(dtype: np.dtype):
    from foxglove.messages import PackedElementField, PackedElementFieldNumericType as T

    kinds = {"f4": T.Float32, "f8": T.Float64, "u1": T.Uint8, "i4": T.Int32, "u4": T.Uint32}
    return [
        PackedElementField(
            name=name, offset=dtype.fields[name][1], type=kinds[dtype.fields[name][0].str[1:]]
        )
        for name in dtype.names
    ]


def _timestamp(stamp_ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))


def packed_cloud(points: np.ndarray, frame_id: str, stamp_ns: int):
    """
    Return a ``foxglove.PointCloud`` of a structured array.

    Fields from its dtype, stride its itemsize.
    """
    from foxglove.messages import Pose, PointCloud, Quaternion, Vector3

    return PointCloud(
        timestamp=_timestamp(stamp_ns),
        frame_id=frame_id,
        pose=Pose(
            position=Vector3(x=0.0, y=0.0, z=0.0),
            orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        point_stride=points.dtype.itemsize,
        fields=_fields(points.dtype),
        data=np.ascontiguousarray(points).tobytes(),
    )


def belief_cloud(grid: BeliefGrid, frame_id: str = "world", stamp_ns: int = 0):
    return packed_cloud(belief_points(grid), frame_id, stamp_ns)


def camera_points(xyz, max_points: int, rng_seed: int = 0) -> np.ndarray:
    """Finite points of a camera cloud, evenly subsampled to at most ``max_points``."""
    pts = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(np.int64)]
    out = np.empty(len(pts), dtype=XYZ_DTYPE)
    out["x"], out["y"], out["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    return out


def camera_cloud(xyz, frame_id: str = "world", stamp_ns: int = 0, max_points: int = 200_000):
    return packed_cloud(camera_points(xyz, max_points), frame_id, stamp_ns)


def _kind_colors() -> dict:
    kinds = load_yaml(msg_def_path("primitives.yaml"))["kinds"]
    return {k: tuple(float(c) for c in v.get("color", (1, 1, 1, 1))) for k, v in kinds.items()}


def _quaternion_z_to(axis) -> tuple:
    """(x, y, z, w) turning +z onto ``axis``."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, a))
    if c < -1.0 + 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    v = np.cross(z, a)
    q = np.array([v[0], v[1], v[2], 1.0 + c])
    q /= np.linalg.norm(q)
    return tuple(float(x) for x in q)


def entity_id(prim) -> str:
    return f"{prim.kind}/{prim.id}"


def scene_update(primitives, frame_id: str = "world", stamp_ns: int = 0):
    """
    Return a ``foxglove.SceneUpdate``.

    Delete all, then one entity per primitive (id ``<kind>/<id>``).
    """
    from foxglove.messages import (
        Color,
        CylinderPrimitive,
        KeyValuePair,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneEntityDeletion,
        SceneEntityDeletionType,
        SceneUpdate,
        SpherePrimitive,
        TriangleListPrimitive,
        Vector3,
    )

    colors = _kind_colors()
    ts = _timestamp(stamp_ns)
    entities = []
    for p in primitives:
        r, g, b, a = colors.get(p.kind, (1.0, 1.0, 1.0, 1.0))
        color = Color(r=r, g=g, b=b, a=a)
        kw = {}
        if p.kind == "plane":
            poly = np.asarray(p.polygon, dtype=np.float64)
            pts = [Point3(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in poly]
            idx = [i for k in range(1, len(pts) - 1) for i in (0, k, k + 1)]
            kw["triangles"] = [
                TriangleListPrimitive(pose=_identity_pose(), points=pts, color=color, indices=idx)
            ]
        elif p.kind == "cylinder":
            qx, qy, qz, qw = _quaternion_z_to(p.axis)
            c = np.asarray(p.center, dtype=np.float64)
            pose = Pose(
                position=Vector3(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                orientation=Quaternion(x=qx, y=qy, z=qz, w=qw),
            )
            d = 2.0 * float(p.radius)
            kw["cylinders"] = [
                CylinderPrimitive(
                    pose=pose,
                    size=Vector3(x=d, y=d, z=float(p.height)),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=color,
                )
            ]
        elif p.kind == "sphere":
            c = np.asarray(p.center, dtype=np.float64)
            pose = Pose(
                position=Vector3(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
            )
            d = 2.0 * float(p.radius)
            kw["spheres"] = [SpherePrimitive(pose=pose, size=Vector3(x=d, y=d, z=d), color=color)]
        else:
            continue
        entities.append(
            SceneEntity(
                timestamp=ts,
                frame_id=frame_id,
                id=entity_id(p),
                metadata=[
                    KeyValuePair(key="kind", value=p.kind),
                    KeyValuePair(key="primitive_id", value=str(p.id)),
                ],
                **kw,
            )
        )
    return SceneUpdate(
        deletions=[SceneEntityDeletion(timestamp=ts, type=SceneEntityDeletionType.All, id="")],
        entities=entities,
    )


def primitives_json(primitives) -> dict:
    """
    Return the primitives as plain JSON for the pilot page (/pilot/primitives).

    What it draws and picks.
    """
    out = []
    for p in primitives:
        e = {"kind": p.kind, "id": int(p.id)}
        if p.kind == "plane":
            e["polygon"] = np.asarray(p.polygon, dtype=float).round(5).tolist()
            e["normal"] = np.asarray(p.normal, dtype=float).round(6).tolist()
        else:
            e["center"] = np.asarray(p.center, dtype=float).round(5).tolist()
            e["radius"] = round(float(p.radius), 5)
            if p.kind == "cylinder":
                e["axis"] = np.asarray(p.axis, dtype=float).round(6).tolist()
                e["height"] = round(float(p.height), 5)
        out.append(e)
    return {"primitives": out}


def _identity_pose():
    from foxglove.messages import Pose, Quaternion, Vector3

    return Pose(
        position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    )


# --- status --------------------------------------------------------------------------------------


def diagnostics_json(stamp_ns: int, statuses) -> dict:
    """
    Return a DiagnosticArray as JSON.

    ``statuses`` are (level, name, message, hardware_id, {key: value}).
    """
    return {
        "header": {
            "stamp": {
                "sec": int(stamp_ns // 1_000_000_000),
                "nanosec": int(stamp_ns % 1_000_000_000),
            },
            "frame_id": "",
        },
        "status": [
            {
                "level": int(level),
                "name": name,
                "message": message,
                "hardware_id": hw,
                "values": [{"key": str(k), "value": str(v)} for k, v in values.items()],
            }
            for level, name, message, hw, values in statuses
        ],
    }


def primitive_uncertainty(grid: BeliefGrid) -> dict[int, float]:
    """
    Return, per primitive id, the largest uncertainty m(X) of its poses.

    This is what the executor drives below a bound.
    """
    ids = np.asarray(grid.poses.primitive_ids, dtype=np.int64)
    if ids.size == 0:
        return {}
    uniq, inv = np.unique(ids, return_inverse=True)
    worst = np.full(len(uniq), -np.inf)
    np.maximum.at(worst, inv, np.asarray(grid.uncertainty, dtype=np.float64))
    return {int(u): float(w) for u, w in zip(uniq, worst)}


@dataclass
class Summary:
    """
    The page's status line.

    What the robot does, its last outcome, observations so far, uncertainty.
    """

    executor: dict = field(default_factory=dict)  # the executor's status key-values
    observations: dict = field(default_factory=dict)  # affordance -> observation messages seen
    pilot_observations: int = 0
    uncertainty: dict = field(default_factory=dict)  # affordance -> {primitive id: max m(X)}
    last_rejection: str = ""

    def to_json(self) -> dict:
        return {
            "state": self.executor.get("state", "unknown"),
            "last_outcome": self.executor.get("last_outcome", ""),
            "executor": dict(self.executor),
            "observations": dict(self.observations),
            "pilot_observations": self.pilot_observations,
            "uncertainty": {
                a: {str(k): round(v, 4) for k, v in u.items()} for a, u in self.uncertainty.items()
            },
            "last_rejection": self.last_rejection,
        }


CLIENT_SCHEMAS = {
    POSE_STAMPED_SCHEMA: {
        "type": "object",
        "properties": {
            "header": {"type": "object", "properties": {"frame_id": {"type": "string"}}},
            "pose": {
                "type": "object",
                "properties": {
                    "position": {
                        "type": "object",
                        "properties": {k: {"type": "number"} for k in "xyz"},
                    },
                    "orientation": {
                        "type": "object",
                        "properties": {k: {"type": "number"} for k in "xyzw"},
                    },
                },
            },
        },
    },
    EVIDENCE_SCHEMA: {
        "type": "object",
        "properties": {
            "evidence": {"type": "string", "enum": list(EVIDENCE)},
            "eta": {"type": "number"},
            "pose": {"type": "object"},
            "primitive_id": {"type": "integer"},
            "sigma_pos": {"type": "number"},
            "sigma_rot": {"type": "number"},
        },
        "required": ["evidence", "eta"],
    },
    EXECUTOR_SCHEMA: {
        "type": "object",
        "properties": {"command": {"type": "string", "enum": list(EXECUTOR_COMMANDS)}},
        "required": ["command"],
    },
}
