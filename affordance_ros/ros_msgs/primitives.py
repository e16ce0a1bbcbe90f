"""
Primitives <-> visualization_msgs/MarkerArray, laid out as msg_defs/primitives.yaml says.

The layout file decides the namespace and marker type of each primitive
kind, its display colour, and for every parameter of the dataclasses in
:mod:`affordance_ros.core.primitives` the Marker field that carries it:

* ``{field: id}`` -- ``Marker.id`` (int32);
* ``{field: pose.position}`` -- a 3-vector in ``pose.position``;
* ``{field: scale.x, factor: f, also: [...]}`` -- a scalar times ``f`` (a
  power of two keeps it exact) in ``scale.x`` (and copied to the ``also``
  fields for display);
* ``{field: points, encoding: triangle_fan}`` -- a polygon as a fan of
  triangles in ``Marker.points``;
* ``{field: text, key: k}`` -- entry ``k`` of a JSON object in ``Marker.text``.

:func:`primitives_to_marker_array` and :func:`marker_array_to_primitives`
round-trip every parameter exactly (see the exactness notes in the YAML
file). No rclpy import: messages are plain objects.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..affordances.checks import degenerate
from ..core.primitives import Cylinder, Plane, Sphere
from ..paths import load_yaml, msg_def_path

LAYOUT_FILE = "primitives.yaml"
PRIMITIVE_CLASSES = {
    cls.__dataclass_fields__["kind"].default: cls for cls in (Plane, Cylinder, Sphere)
}
_INT32_MAX = 2**31 - 1
_SCALAR_FIELDS = ("scale.x", "scale.y", "scale.z")
_FIELDS = ("id", "points", "text", "pose.position") + _SCALAR_FIELDS
_POSE_MODES = ("identity", "axis_to_z", "identity_orientation")


class PrimitiveMessageError(ValueError):
    """A primitive that cannot be encoded, or a MarkerArray that does not follow the layout."""


@dataclass(frozen=True)
class FieldRule:
    """Where one primitive parameter lives in a Marker."""

    param: str
    field: str
    key: str | None = None
    factor: float = 1.0
    also: tuple = ()
    encoding: str | None = None


@dataclass(frozen=True)
class KindLayout:
    kind: str
    ns: str
    marker_type: int
    marker_type_name: str
    color: tuple
    pose: str
    scale: tuple | None
    rules: tuple

    def rule(self, param: str) -> FieldRule:
        return next(r for r in self.rules if r.param == param)


@dataclass(frozen=True)
class PrimitiveLayout:
    """The parsed msg_defs/primitives.yaml."""

    version: int
    clear_ns: str
    clear_id: int
    clear_action: int
    kinds: dict  # kind -> KindLayout
    by_ns: dict  # ns -> KindLayout


def _dataclass_params(cls) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init]


def load_layout(path: str | Path | None = None) -> PrimitiveLayout:
    """
    Parse and validate the layout file (default: msg_defs/primitives.yaml).

    Every init parameter of Plane, Cylinder and Sphere must be mapped to a
    field, no two parameters of a kind may share a field (or text key), and
    namespaces must be distinct.
    """
    from visualization_msgs.msg import Marker

    path = Path(path) if path is not None else msg_def_path(LAYOUT_FILE)
    data = load_yaml(path)
    where = str(path)
    if data.get("text_encoding") != "json":
        raise PrimitiveMessageError(f"{where}: text_encoding must be 'json'")
    clear = data.get("clear_marker") or {}
    try:
        clear_action = int(getattr(Marker, str(clear.get("action", "DELETEALL"))))
    except AttributeError as exc:
        raise PrimitiveMessageError(
            f"{where}: unknown clear_marker action {clear.get('action')!r}"
        ) from exc
    kinds = {}
    for kind, spec in (data.get("kinds") or {}).items():
        if kind not in PRIMITIVE_CLASSES:
            raise PrimitiveMessageError(f"{where}: unknown primitive kind {kind!r}")
        try:
            type_name = str(spec["marker_type"])
            marker_type = int(getattr(Marker, type_name))
        except (KeyError, AttributeError) as exc:
            raise PrimitiveMessageError(
                f"{where}: {kind}: missing or unknown marker_type"
            ) from exc
        pose = spec.get("pose", "identity")
        if pose not in _POSE_MODES:
            raise PrimitiveMessageError(f"{where}: {kind}: pose must be one of {_POSE_MODES}")
        rules = []
        used = set()
        for param, r in (spec.get("fields") or {}).items():
            fld = r.get("field")
            if fld not in _FIELDS:
                raise PrimitiveMessageError(
                    f"{where}: {kind}.{param}: field must be one of {_FIELDS}"
                )
            rule = FieldRule(
                param=param,
                field=fld,
                key=r.get("key"),
                factor=float(r.get("factor", 1.0)),
                also=tuple(r.get("also", ())),
                encoding=r.get("encoding"),
            )
            if fld == "text" and not rule.key:
                raise PrimitiveMessageError(f"{where}: {kind}.{param}: text fields need a key")
            if fld == "points" and rule.encoding not in ("triangle_fan", "list"):
                raise PrimitiveMessageError(
                    f"{where}: {kind}.{param}: points encoding must be triangle_fan or list"
                )
            if rule.factor == 0 or not math.isfinite(rule.factor):
                raise PrimitiveMessageError(
                    f"{where}: {kind}.{param}: factor must be finite and non-zero"
                )
            if any(a not in _SCALAR_FIELDS for a in rule.also):
                raise PrimitiveMessageError(
                    f"{where}: {kind}.{param}: 'also' may only name {_SCALAR_FIELDS}"
                )
            slot = (fld, rule.key) if fld == "text" else fld
            if slot in used:
                raise PrimitiveMessageError(
                    f"{where}: {kind}: two parameters are stored in {slot}"
                )
            used.add(slot)
            rules.append(rule)
        params = [f.name for f in _dataclass_params(PRIMITIVE_CLASSES[kind])]
        missing = [n for n in params if n not in {r.param for r in rules}]
        extra = [r.param for r in rules if r.param not in params]
        if missing or extra:
            raise PrimitiveMessageError(
                f"{where}: {kind}: unmapped parameters {missing}, unknown parameters {extra}"
            )
        color = tuple(float(c) for c in spec.get("color", (1.0, 1.0, 1.0, 1.0)))
        if len(color) != 4:
            raise PrimitiveMessageError(f"{where}: {kind}: color must be [r, g, b, a]")
        scale = spec.get("scale")
        kinds[kind] = KindLayout(
            kind=kind,
            ns=str(spec.get("ns", kind)),
            marker_type=marker_type,
            marker_type_name=type_name,
            color=color,
            pose=pose,
            scale=tuple(float(s) for s in scale) if scale is not None else None,
            rules=tuple(rules),
        )
    missing_kinds = sorted(set(PRIMITIVE_CLASSES) - set(kinds))
    if missing_kinds:
        raise PrimitiveMessageError(f"{where}: no layout for kind(s) {missing_kinds}")
    by_ns = {k.ns: k for k in kinds.values()}
    if len(by_ns) != len(kinds) or str(clear.get("ns", "")) in by_ns:
        raise PrimitiveMessageError(f"{where}: namespaces must be distinct")
    return PrimitiveLayout(
        version=int(data.get("version", 1)),
        clear_ns=str(clear.get("ns", "")),
        clear_id=int(clear.get("id", 0)),
        clear_action=clear_action,
        kinds=kinds,
        by_ns=by_ns,
    )


_DEFAULT_LAYOUT: PrimitiveLayout | None = None


def default_layout() -> PrimitiveLayout:
    """Return the layout of msg_defs/primitives.yaml, parsed once."""
    global _DEFAULT_LAYOUT
    if _DEFAULT_LAYOUT is None:
        _DEFAULT_LAYOUT = load_layout()
    return _DEFAULT_LAYOUT


# ----------------------------------------------------------------------------- helpers


def _finite_float(value, what: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise PrimitiveMessageError(f"{what} is not finite ({v})")
    return v


def _vector(value, what: str, n: int = 3) -> list[float]:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise PrimitiveMessageError(f"{what} must be {n} finite numbers, got {value!r}")
    return [float(v) for v in arr]


def _quaternion_z_to(axis) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the shortest rotation taking +z onto ``axis`` (display only)."""
    a = np.asarray(axis, dtype=np.float64)
    norm = np.linalg.norm(a)
    if not np.isfinite(norm) or norm < 1e-12:
        return 0.0, 0.0, 0.0, 1.0
    a = a / norm
    if a[2] < -1.0 + 1e-12:
        return 1.0, 0.0, 0.0, 0.0
    q = np.array([-a[1], a[0], 0.0, 1.0 + a[2]])
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


def _fan(polygon: np.ndarray) -> np.ndarray:
    """Triangle-fan vertex list (3 (M-2), 3) of an (M, 3) polygon."""
    m = len(polygon)
    i = np.arange(1, m - 1)
    tri = np.stack([np.zeros(m - 2, dtype=np.int64), i, i + 1], axis=1).reshape(-1)
    return polygon[tri]


def _unfan(points: np.ndarray, what: str) -> np.ndarray:
    """Return the polygon of a triangle-fan vertex list; raises if the list is not a fan."""
    if len(points) < 3 or len(points) % 3:
        raise PrimitiveMessageError(
            f"{what}: triangle fan needs 3 (M - 2) >= 3 points, got {len(points)}"
        )
    tri = points.reshape(-1, 3, 3)
    if not (
        np.array_equal(tri[:, 0], np.broadcast_to(tri[0, 0], tri[:, 0].shape))
        and np.array_equal(tri[1:, 1], tri[:-1, 2])
    ):
        raise PrimitiveMessageError(f"{what}: points are not a triangle fan")
    return np.concatenate([tri[0], tri[1:, 2]], axis=0)


def _points_array(points) -> np.ndarray:
    if len(points) == 0:
        return np.zeros((0, 3))
    return np.array([[p.x, p.y, p.z] for p in points], dtype=np.float64)


# ----------------------------------------------------------------------------- encoding


def _color(rgba):
    from std_msgs.msg import ColorRGBA

    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def primitive_to_marker(prim, header=None, layout: PrimitiveLayout | None = None):
    """
    Return one visualization_msgs/Marker for one primitive.

    Raises PrimitiveMessageError if it is not encodable.
    """
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker

    layout = layout or default_layout()
    kind = getattr(prim, "kind", None)
    if kind not in layout.kinds:
        raise PrimitiveMessageError(f"not a primitive: {prim!r}")
    kl = layout.kinds[kind]
    m = Marker()
    if header is not None:
        m.header = header
    m.ns = kl.ns
    m.type = kl.marker_type
    m.action = Marker.ADD
    m.color = _color(kl.color)
    m.frame_locked = False
    m.pose.orientation.w = 1.0
    if kl.scale is not None:
        m.scale.x, m.scale.y, m.scale.z = kl.scale
    text = {}
    for rule in kl.rules:
        value = getattr(prim, rule.param)
        what = f"{kind} {getattr(prim, 'id', '?')}: {rule.param}"
        if rule.field == "id":
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, np.integer))
                or not 0 <= value <= _INT32_MAX
            ):
                raise PrimitiveMessageError(
                    f"{what} must be an integer in [0, 2**31 - 1], got {value!r}"
                )
            m.id = int(value)
        elif rule.field == "pose.position":
            m.pose.position.x, m.pose.position.y, m.pose.position.z = _vector(value, what)
        elif rule.field in _SCALAR_FIELDS:
            v = _finite_float(value, what) * rule.factor
            for f in (rule.field, *rule.also):
                setattr(m.scale, f.split(".")[1], v)
        elif rule.field == "points":
            poly = np.asarray(value, dtype=np.float64)
            if poly.ndim != 2 or poly.shape[1] != 3 or not np.all(np.isfinite(poly)):
                raise PrimitiveMessageError(f"{what} must be an (M, 3) array of finite numbers")
            if rule.encoding == "triangle_fan":
                if len(poly) < 3:
                    raise PrimitiveMessageError(
                        f"{what} needs at least 3 vertices for a triangle fan, has {len(poly)}"
                    )
                poly = _fan(poly)
            m.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in poly]
        elif rule.field == "text":
            arr = np.asarray(value)
            if arr.ndim == 0:
                if np.issubdtype(arr.dtype, np.integer):
                    text[rule.key] = int(value)
                else:
                    text[rule.key] = _finite_float(value, what)
            else:
                text[rule.key] = _vector(value, what, n=arr.size)
    if kl.pose == "identity":
        m.pose.position.x = m.pose.position.y = m.pose.position.z = 0.0
    elif kl.pose == "axis_to_z":
        axis_rule = next((r for r in kl.rules if r.param == "axis"), None)
        if axis_rule is not None:
            q = _quaternion_z_to(getattr(prim, "axis"))
            (
                m.pose.orientation.x,
                m.pose.orientation.y,
                m.pose.orientation.z,
                m.pose.orientation.w,
            ) = q
    if text:
        m.text = json.dumps(text, allow_nan=False, separators=(",", ":"))
    return m


def primitives_to_marker_array(primitives, header=None, layout: PrimitiveLayout | None = None):
    """
    Return a MarkerArray: the clear marker of the layout, then one marker per primitive.

    ``header`` (std_msgs/Header: the cloud's frame_id and stamp) is copied
    into every marker. Raises :class:`PrimitiveMessageError` if a primitive
    cannot be encoded (non-finite value, id out of int32 range, plane
    polygon with fewer than 3 vertices, duplicate id within a kind).
    """
    from visualization_msgs.msg import Marker, MarkerArray

    layout = layout or default_layout()
    clear = Marker()
    if header is not None:
        clear.header = header
    clear.ns = layout.clear_ns
    clear.id = layout.clear_id
    clear.action = layout.clear_action
    markers = [clear]
    seen = set()
    for prim in primitives:
        m = primitive_to_marker(prim, header, layout)
        if (m.ns, m.id) in seen:
            raise PrimitiveMessageError(f"two {prim.kind}s share id {m.id}")
        seen.add((m.ns, m.id))
        markers.append(m)
    return MarkerArray(markers=markers)


# ----------------------------------------------------------------------------- decoding


def marker_to_primitive(marker, layout: PrimitiveLayout | None = None):
    """
    Return the primitive of one marker.

    Raises PrimitiveMessageError if the marker does not follow the layout.
    """
    layout = layout or default_layout()
    kl = layout.by_ns.get(marker.ns)
    if kl is None:
        raise PrimitiveMessageError(f"marker namespace {marker.ns!r} is not in the layout")
    what = f"marker {marker.ns}/{marker.id}"
    if marker.type != kl.marker_type:
        raise PrimitiveMessageError(
            f"{what}: type {marker.type}, expected {kl.marker_type_name} ({kl.marker_type})"
        )
    if kl.scale is not None and (marker.scale.x, marker.scale.y, marker.scale.z) != kl.scale:
        raise PrimitiveMessageError(f"{what}: scale must be {kl.scale}")
    if kl.pose == "identity":
        p, o = marker.pose.position, marker.pose.orientation
        if (p.x, p.y, p.z, o.x, o.y, o.z, o.w) != (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0):
            raise PrimitiveMessageError(f"{what}: pose must be the identity")
    text = None
    if any(r.field == "text" for r in kl.rules):
        try:
            text = json.loads(marker.text)
        except (TypeError, ValueError) as exc:
            raise PrimitiveMessageError(f"{what}: text is not JSON: {exc}") from exc
        if not isinstance(text, dict):
            raise PrimitiveMessageError(f"{what}: text must be a JSON object")
    cls = PRIMITIVE_CLASSES[kl.kind]
    types = {f.name: str(f.type) for f in _dataclass_params(cls)}
    values = {}
    for rule in kl.rules:
        where = f"{what}: {rule.param}"
        if rule.field == "id":
            raw = int(marker.id)
        elif rule.field == "pose.position":
            pp = marker.pose.position
            raw = [pp.x, pp.y, pp.z]
        elif rule.field in _SCALAR_FIELDS:
            raw = getattr(marker.scale, rule.field.split(".")[1]) / rule.factor
        elif rule.field == "points":
            pts = _points_array(marker.points)
            raw = _unfan(pts, where) if rule.encoding == "triangle_fan" else pts
        else:
            if rule.key not in text:
                raise PrimitiveMessageError(f"{where}: key {rule.key!r} missing from text")
            raw = text[rule.key]
        values[rule.param] = _convert(raw, types[rule.param], where)
    return cls(**values)


def _convert(raw, typ: str, where: str):
    if "ndarray" in typ:
        try:
            arr = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise PrimitiveMessageError(f"{where}: not numbers: {raw!r}") from exc
        if not np.all(np.isfinite(arr)):
            raise PrimitiveMessageError(f"{where}: not finite")
        return arr
    if typ == "int":
        if isinstance(raw, bool) or not isinstance(raw, (int, np.integer)):
            raise PrimitiveMessageError(f"{where}: expected an integer, got {raw!r}")
        return int(raw)
    if typ == "float":
        if isinstance(raw, bool) or not isinstance(raw, (int, float, np.floating, np.integer)):
            raise PrimitiveMessageError(f"{where}: expected a number, got {raw!r}")
        v = float(raw)
        if not math.isfinite(v):
            raise PrimitiveMessageError(f"{where}: not finite")
        return v
    raise PrimitiveMessageError(f"{where}: unsupported parameter type {typ}")  # pragma: no cover


def marker_array_to_primitives(msg, layout: PrimitiveLayout | None = None) -> list:
    """
    Return all primitives of a MarkerArray, in message order.

    DELETE / DELETEALL markers are skipped.
    """
    from visualization_msgs.msg import Marker

    layout = layout or default_layout()
    out = []
    for marker in msg.markers:
        if marker.action in (Marker.DELETE, Marker.DELETEALL):
            continue
        out.append(marker_to_primitive(marker, layout))
    return out


def primitives_from_msg(msg) -> tuple[list, list[str]]:
    """
    Usable primitives of a visualization_msgs/MarkerArray, and a line per skipped marker.

    Lenient: markers of unknown kinds, degenerate shapes
    (:func:`~affordance_ros.affordances.checks.degenerate`) and duplicate ids are skipped with a
    reason, the rest are returned.
    """
    from visualization_msgs.msg import Marker

    prims, problems, seen = [], [], set()
    for i, marker in enumerate(getattr(msg, "markers", [])):
        if marker.action in (Marker.DELETE, Marker.DELETEALL):
            continue
        try:
            p = marker_to_primitive(marker)
        except (PrimitiveMessageError, ValueError, TypeError, KeyError) as exc:
            problems.append(f"marker {i} (ns {marker.ns!r}, id {marker.id}): {exc}")
            continue
        reason = degenerate(p)
        if reason is None and p.id in seen:
            reason = f"duplicate primitive id {p.id}"
        if reason is not None:
            problems.append(f"primitive {getattr(p, 'id', '?')} ({marker.ns}): {reason}")
            continue
        seen.add(p.id)
        prims.append(p)
    return prims, problems
