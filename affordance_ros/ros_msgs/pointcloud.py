"""
sensor_msgs/PointCloud2 <-> numpy structured arrays, with strict validation.

General purpose: any node that publishes or reads a point cloud (primitive
extraction, belief grids rendered as clouds, ...) uses this module.

Field descriptions
------------------
A cloud's fields are described as a list of ``(name, datatype, count)``:

* ``name``: the PointField name (``"x"``, ``"rgb"``, ``"belief"``, ...);
* ``datatype``: a PointField constant (1 INT8, 2 UINT8, 3 INT16, 4 UINT16,
  5 INT32, 6 UINT32, 7 FLOAT32, 8 FLOAT64) or its name (``"float32"``, ...);
* ``count``: the number of elements of the field (1 for scalars).

Produced layout (:func:`create_cloud`)
--------------------------------------
Fields are packed in the given order without padding, each at the byte
offset right after the previous one (offset = sum of the sizes of the fields
before it; size = element size * count). ``point_step`` is the sum of all
field sizes, ``row_step = point_step * width``, ``is_bigendian = False``
(little endian, the byte order of every supported platform), ``data`` holds
``row_step * height`` bytes. A 1-D input gives an unorganized cloud
(``height = 1``, ``width = N``); a 2-D input ``(H, W)`` gives an organized one.

How the data are built (:func:`pack_points`): the fields are written straight
into an ``array.array('B')`` through a numpy ``uint8`` view of it, field by
field in blocks of :data:`PACK_CHUNK` points, so that a block of records stays
in the CPU cache while every field is written. ``array.array('B')`` is what the
generated PointCloud2 class stores ``data`` as: it copies one with a single
memcpy (as it does ``bytes``), whereas a numpy array would be converted
element by element, about 100 times slower. There is no intermediate
structured array and no ``bytes`` copy; the bytes are those a packed
structured array's ``tobytes()`` would give.

Accepted layout (:func:`read_cloud`)
------------------------------------
Any field order, any offsets, padding between fields and at the end of a
point, and padding at the end of a row (``row_step > width * point_step``).
Rejected with :class:`PointCloudError` (message says which check failed):
negative or non-integer sizes, more than ``max_points`` points (checked before
the data are touched), ``is_bigendian`` set (unless ``allow_big_endian``),
unknown datatypes, duplicate or empty field names, ``count < 1``, fields that
overlap or reach beyond ``point_step``, ``point_step = 0``,
``row_step < width * point_step``, data shorter or longer than
``row_step * height``, and required fields that are missing or have the wrong
datatype or count. The result is a zero-copy view of ``msg.data`` (a copy only
when rows are padded) with shape ``(height, width)``.

Nothing here imports rclpy; sensor_msgs is imported only when a message is
built, so parsing also works on duck-typed message objects in tests.
"""

from __future__ import annotations

import array as _array
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: PointField datatype constant -> little-endian numpy type.
DATATYPES: dict[int, np.dtype] = {
    1: np.dtype("<i1"),
    2: np.dtype("<u1"),
    3: np.dtype("<i2"),
    4: np.dtype("<u2"),
    5: np.dtype("<i4"),
    6: np.dtype("<u4"),
    7: np.dtype("<f4"),
    8: np.dtype("<f8"),
}
#: Names accepted for datatypes, e.g. ``"float32"`` -> 7.
DATATYPE_NAMES: dict[str, int] = {
    "int8": 1,
    "uint8": 2,
    "int16": 3,
    "uint16": 4,
    "int32": 5,
    "uint32": 6,
    "float32": 7,
    "float64": 8,
}
_NUMPY_TO_DATATYPE = {dt.newbyteorder("=").str[1:]: code for code, dt in DATATYPES.items()}

#: Default upper bound on the number of points of a cloud (about 7 full HD frames' worth of VGA).
DEFAULT_MAX_POINTS = 2_000_000
#: Points per block in :func:`pack_points` (16384 records of 60 bytes, about 1 MB: fits in L2
#: cache).
PACK_CHUNK = 16384


# defined with the ROS-free core (perception/cloud.py), which raises it for bad arrays too
from ..perception.cloud import PointCloudError  # noqa: E402


@dataclass(frozen=True)
class FieldSpec:
    """One field of a cloud: name, PointField datatype constant, element count, byte offset."""

    name: str
    datatype: int
    count: int = 1
    offset: int = 0

    @property
    def itemsize(self) -> int:
        return DATATYPES[self.datatype].itemsize * self.count

    @property
    def datatype_name(self) -> str:
        return next(k for k, v in DATATYPE_NAMES.items() if v == self.datatype)


def datatype_code(datatype) -> int:
    """
    Return the PointField datatype constant of ``datatype``.

    ``datatype`` is a constant, a name or a numpy dtype.
    """
    if isinstance(datatype, (bool, np.bool_)):
        raise PointCloudError(f"invalid datatype {datatype!r}")
    if isinstance(datatype, (int, np.integer)):
        code = int(datatype)
        if code not in DATATYPES:
            raise PointCloudError(f"unknown PointField datatype {code} (expected 1..8)")
        return code
    if isinstance(datatype, str) and datatype.lower() in DATATYPE_NAMES:
        return DATATYPE_NAMES[datatype.lower()]
    try:
        key = np.dtype(datatype).newbyteorder("=").str[1:]
    except TypeError as exc:
        raise PointCloudError(f"invalid datatype {datatype!r}") from exc
    if key not in _NUMPY_TO_DATATYPE:
        raise PointCloudError(f"numpy type {np.dtype(datatype)} has no PointField datatype")
    return _NUMPY_TO_DATATYPE[key]


def packed_fields(fields: Iterable) -> list[FieldSpec]:
    """
    Return the FieldSpecs of ``(name, datatype[, count])`` tuples packed in order.

    They are the produced layout.
    """
    specs: list[FieldSpec] = []
    offset = 0
    seen: set[str] = set()
    for item in fields:
        if isinstance(item, FieldSpec):
            name, datatype, count = item.name, item.datatype, item.count
        else:
            item = tuple(item)
            if len(item) not in (2, 3):
                raise PointCloudError(
                    f"field description {item!r}: expected (name, datatype, count)"
                )
            name, datatype = item[0], item[1]
            count = item[2] if len(item) == 3 else 1
        if not isinstance(name, str) or not name:
            raise PointCloudError(f"field name {name!r}: expected a non-empty string")
        if name in seen:
            raise PointCloudError(f"field {name!r} appears twice")
        if not isinstance(count, (int, np.integer)) or isinstance(count, bool) or count < 1:
            raise PointCloudError(f"field {name!r}: count {count!r} must be an integer >= 1")
        seen.add(name)
        spec = FieldSpec(name, datatype_code(datatype), int(count), offset)
        specs.append(spec)
        offset += spec.itemsize
    return specs


def structured_dtype(
    specs: Sequence[FieldSpec], point_step: int | None = None, big_endian: bool = False
) -> np.dtype:
    """Numpy structured dtype of fields at their offsets; ``itemsize = point_step``."""
    order = ">" if big_endian else "<"
    formats = []
    for s in specs:
        base = DATATYPES[s.datatype].newbyteorder(order)
        formats.append(base if s.count == 1 else (base, (s.count,)))
    step = (
        point_step
        if point_step is not None
        else max((s.offset + s.itemsize for s in specs), default=0)
    )
    return np.dtype({
        "names": [s.name for s in specs],
        "formats": formats,
        "offsets": [s.offset for s in specs],
        "itemsize": step,
    })


def _point_field_msgs(specs: Sequence[FieldSpec]):
    from sensor_msgs.msg import PointField

    return [
        PointField(name=s.name, offset=s.offset, datatype=s.datatype, count=s.count) for s in specs
    ]


def _fill_header(msg, header, frame_id, stamp) -> None:
    if header is not None:
        msg.header = header
    if frame_id is not None:
        msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp


def pack_points(
    columns: Mapping[str, object], specs: Sequence[FieldSpec], n: int, *, chunk: int | None = None
) -> _array.array:
    """
    Pack the ``n`` point records of ``specs`` into an ``array.array('B')`` (``PointCloud2.data``).

    ``columns`` maps every field name of ``specs`` to its values: anything
    that reshapes to ``(n, count)`` in C order ((n,) for a scalar field, a
    strided view such as ``positions[:, 0, 2]`` is fine). Values are converted
    to the field's type as numpy assignment does (``unsafe`` casting, the same
    as assigning to a structured array's field). Fields must not overlap;
    bytes covered by no field are zero. Written in blocks of ``chunk`` points
    (default :data:`PACK_CHUNK`, see the module docstring); the result does
    not depend on ``chunk``.
    """
    chunk = PACK_CHUNK if chunk is None else int(chunk)
    step = max((s.offset + s.itemsize for s in specs), default=0)
    n = int(n)
    data = _array.array("B", [0]) * (n * step)
    if n == 0 or step == 0:
        return data
    if chunk < 1:
        raise PointCloudError(f"chunk must be >= 1, got {chunk}")
    buf = np.frombuffer(data, dtype=np.uint8).reshape(n, step)
    pairs = []
    for s in specs:
        if s.name not in columns:
            raise PointCloudError(f"no values for field {s.name!r}")
        try:
            values = np.asarray(columns[s.name]).reshape(n, s.count)
        except ValueError as exc:
            raise PointCloudError(
                f"field {s.name!r}: values do not fit {n} points x {s.count} ({exc})"
            ) from None
        view = buf[:, s.offset:s.offset + s.itemsize].view(
            DATATYPES[s.datatype]
        )  # (n, count), strided
        pairs.append((view, values))
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        for view, values in pairs:
            view[start:stop] = values[start:stop]
    return data


def cloud_from_columns(
    columns: Mapping[str, object],
    fields: Iterable,
    shape,
    *,
    header=None,
    frame_id: str | None = None,
    stamp=None,
    is_dense: bool | None = None,
):
    """
    Return a sensor_msgs/PointCloud2 of per-field value arrays, in the packed layout of ``fields``.

    ``shape`` is ``(N,)`` (unorganized) or ``(H, W)`` (organized); ``columns``
    maps each field name to values that reshape to ``(H * W, count)`` (see
    :func:`pack_points`). Gives the same message as :func:`create_cloud` of a
    structured array holding these values, without building that array.
    ``is_dense`` defaults to "no NaN in any floating-point field".
    """
    from sensor_msgs.msg import PointCloud2

    shape = tuple(int(x) for x in shape)
    if len(shape) not in (1, 2):
        raise PointCloudError(f"cloud shape must be (N,) or (H, W), got {shape}")
    specs = packed_fields(fields)
    height, width = (1, shape[0]) if len(shape) == 1 else shape
    step = max((s.offset + s.itemsize for s in specs), default=0)
    data = pack_points(columns, specs, height * width)
    msg = PointCloud2()
    _fill_header(msg, header, frame_id, stamp)
    msg.height = height
    msg.width = width
    msg.fields = _point_field_msgs(specs)
    msg.is_bigendian = False
    msg.point_step = step
    msg.row_step = step * width
    if is_dense is None:
        is_dense = True
        if len(data):
            buf = np.frombuffer(data, dtype=np.uint8).reshape(-1, step)
            for s in specs:
                if (
                    s.datatype in (7, 8)
                    and np.isnan(
                        buf[:, s.offset:s.offset + s.itemsize].view(DATATYPES[s.datatype])
                    ).any()
                ):
                    is_dense = False
                    break
    msg.data = data
    msg.is_dense = bool(is_dense)
    return msg


def create_cloud(
    array: np.ndarray,
    fields: Iterable | None = None,
    *,
    header=None,
    frame_id: str | None = None,
    stamp=None,
    is_dense: bool | None = None,
):
    """
    Return a sensor_msgs/PointCloud2 holding a structured array of shape (N,) or (H, W).

    ``fields`` ((name, datatype, count) tuples) selects, orders and converts the
    fields of ``array``; by default all fields of ``array`` are used with their
    own types. The layout produced is described in the module docstring.
    ``is_dense`` defaults to "no NaN in any floating-point field".
    """
    arr = np.asarray(array)
    if arr.dtype.names is None:
        raise PointCloudError(
            "create_cloud expects a structured array; use create_xyz_cloud for (N, 3) points"
        )
    if arr.ndim not in (1, 2):
        raise PointCloudError(f"structured array must have shape (N,) or (H, W), got {arr.shape}")
    if fields is None:
        fields = []
        for name in arr.dtype.names:
            sub = arr.dtype.fields[name][0]
            base, shape = (sub.base, sub.shape) if sub.shape else (sub, ())
            count = int(np.prod(shape)) if shape else 1
            fields.append((name, base, count))
    specs = packed_fields(fields)
    for s in specs:
        if s.name not in arr.dtype.names:
            raise PointCloudError(f"field {s.name!r} is not in the array (has {arr.dtype.names})")
    return cloud_from_columns(
        {s.name: arr[s.name] for s in specs},
        specs,
        arr.shape,
        header=header,
        frame_id=frame_id,
        stamp=stamp,
        is_dense=is_dense,
    )


def create_xyz_cloud(
    points: np.ndarray,
    *,
    extra: Mapping[str, np.ndarray] | None = None,
    extra_fields: Iterable | None = None,
    header=None,
    frame_id: str | None = None,
    stamp=None,
    datatype="float32",
):
    """
    Create a PointCloud2 with fields x, y, z, then any ``extra`` per-point fields.

    The fields x, y, z are float32 by default. ``points`` is (N, 3) or organized (H, W, 3); NaN
    marks an invalid point. ``extra`` maps a field name to an array of shape (N,) / (H, W) (or with
    a trailing count axis); ``extra_fields`` optionally gives their (name, datatype, count)
    descriptions, otherwise the arrays' own types are used.
    """
    pts = np.asarray(points)
    if pts.ndim not in (2, 3) or pts.shape[-1] != 3:
        raise PointCloudError(f"points must be (N, 3) or (H, W, 3), got shape {pts.shape}")
    shape = pts.shape[:-1]
    extra = dict(extra or {})
    if extra_fields is None:
        extra_fields = []
        for name, values in extra.items():
            v = np.asarray(values)
            count = int(np.prod(v.shape[len(shape):])) if v.ndim > len(shape) else 1
            extra_fields.append((name, v.dtype, count))
    specs = packed_fields(
        [("x", datatype, 1), ("y", datatype, 1), ("z", datatype, 1), *extra_fields]
    )
    arr = np.empty(shape, dtype=structured_dtype(specs))
    for i, axis in enumerate("xyz"):
        arr[axis] = pts[..., i]
    for s in specs[3:]:
        if s.name not in extra:
            raise PointCloudError(f"extra field {s.name!r} is described but no values were given")
        arr[s.name] = np.asarray(extra[s.name]).reshape(arr[s.name].shape)
    return create_cloud(arr, header=header, frame_id=frame_id, stamp=stamp)


def _as_uint(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise PointCloudError(f"{what} must be an integer, got {value!r}")
    if value < 0:
        raise PointCloudError(f"{what} must be >= 0, got {value}")
    return int(value)


def message_fields(msg) -> list[FieldSpec]:
    """Return the FieldSpecs declared by a PointCloud2 (validated: names, datatypes, counts)."""
    specs = []
    seen = set()
    for f in msg.fields:
        name = f.name
        if not isinstance(name, str) or not name:
            raise PointCloudError(f"a field has an invalid name {name!r}")
        if name in seen:
            raise PointCloudError(f"field {name!r} appears twice")
        seen.add(name)
        datatype = _as_uint(f.datatype, f"field {name!r} datatype")
        if datatype not in DATATYPES:
            raise PointCloudError(
                f"field {name!r} has unknown datatype {datatype} (expected 1..8)"
            )
        count = _as_uint(f.count, f"field {name!r} count")
        if count < 1:
            raise PointCloudError(f"field {name!r} has count {count} (must be >= 1)")
        specs.append(
            FieldSpec(name, datatype, count, _as_uint(f.offset, f"field {name!r} offset"))
        )
    return specs


def _data_buffer(data) -> np.ndarray:
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError, BufferError):
        try:
            return np.asarray(data, dtype=np.uint8).reshape(-1)
        except (TypeError, ValueError, OverflowError) as exc:
            raise PointCloudError(f"data is not a byte sequence ({type(data).__name__})") from exc


def read_cloud(
    msg,
    *,
    required: Mapping[str, object] | Iterable[str] | None = None,
    max_points: int = DEFAULT_MAX_POINTS,
    allow_big_endian: bool = False,
) -> np.ndarray:
    """
    Validate a PointCloud2 and return its points as a structured array of shape (height, width).

    ``required`` lists field names that must exist, or maps names to the
    datatype they must have (a PointField constant or name, e.g.
    ``{"x": "float32", "y": "float32", "z": "float32"}``); mapped fields must
    also have count 1. An empty cloud (0 points) with valid fields gives an
    empty array. See the module docstring for every check; failures raise
    :class:`PointCloudError`.
    """
    height = _as_uint(msg.height, "height")
    width = _as_uint(msg.width, "width")
    n_points = height * width
    if n_points > max_points:
        raise PointCloudError(
            f"cloud has {n_points} points ({height} x {width}), more than max_points={max_points}"
        )
    big_endian = bool(msg.is_bigendian)
    if big_endian and not allow_big_endian:
        raise PointCloudError(
            "cloud is big-endian (is_bigendian = true); only little-endian data are accepted"
        )
    specs = message_fields(msg)
    names = {s.name: s for s in specs}
    if required is not None:
        wanted = dict(required) if isinstance(required, Mapping) else {n: None for n in required}
        missing = [n for n in wanted if n not in names]
        if missing:
            raise PointCloudError(f"cloud lacks required field(s) {missing} (has {sorted(names)})")
        for n, dt in wanted.items():
            if dt is None:
                continue
            code = datatype_code(dt)
            s = names[n]
            if s.datatype != code or s.count != 1:
                raise PointCloudError(
                    f"field {n!r} is {s.datatype_name} x {s.count}, expected "
                    f"{FieldSpec(n, code).datatype_name} x 1"
                )
    point_step = _as_uint(msg.point_step, "point_step")
    row_step = _as_uint(msg.row_step, "row_step")
    if point_step == 0 and specs:
        raise PointCloudError("point_step is 0 but the cloud declares fields")
    ordered = sorted(specs, key=lambda s: s.offset)
    for s in ordered:
        if s.offset + s.itemsize > point_step:
            raise PointCloudError(
                f"field {s.name!r} (offset {s.offset}, {s.itemsize} bytes) reaches beyond"
                f" point_step={point_step}"
            )
    for a, b in zip(ordered, ordered[1:]):
        if a.offset + a.itemsize > b.offset:
            raise PointCloudError(f"fields {a.name!r} and {b.name!r} overlap")
    if row_step < width * point_step:
        raise PointCloudError(
            f"row_step={row_step} is smaller than width * point_step = {width * point_step}"
        )
    buf = _data_buffer(msg.data)
    expected = row_step * height
    if buf.size < expected:
        raise PointCloudError(
            f"data has {buf.size} bytes, shorter than declared row_step * height = {expected}"
        )
    if buf.size > expected:
        raise PointCloudError(
            f"data has {buf.size} bytes, longer than declared row_step * height = {expected}"
        )
    dtype = structured_dtype(specs, point_step, big_endian=big_endian)
    if n_points == 0:
        return np.empty((height, width), dtype=dtype)
    if row_step == width * point_step:
        out = np.frombuffer(buf, dtype=dtype, count=n_points)
    else:
        rows = buf.reshape(height, row_step)[:, : width * point_step]
        out = np.ascontiguousarray(rows).reshape(-1).view(dtype)
    return out.reshape(height, width)


XYZ_FLOAT32 = {"x": "float32", "y": "float32", "z": "float32"}


def read_xyz(
    msg,
    *,
    max_points: int = DEFAULT_MAX_POINTS,
    datatype="float32",
    allow_big_endian: bool = False,
) -> np.ndarray:
    """
    Return the x, y, z fields of a PointCloud2 as a float array of shape (height, width, 3).

    The three fields must exist with ``datatype`` (float32 by default) and
    count 1, in any layout. The result is a native-endian copy; NaN and
    infinite values are passed through (filtering is the caller's job).
    """
    arr = read_cloud(
        msg,
        required={"x": datatype, "y": datatype, "z": datatype},
        max_points=max_points,
        allow_big_endian=allow_big_endian,
    )
    native = DATATYPES[datatype_code(datatype)].newbyteorder("=")
    out = np.empty(arr.shape + (3,), dtype=native)
    for i, axis in enumerate("xyz"):
        out[..., i] = arr[axis]
    return out


def extract_from_msg(extractor, msg, sensor_origin=None, camera_pose=None):
    """
    Primitives of a sensor_msgs/PointCloud2 by a ``perception.PrimitiveExtractor``.

    The x, y, z fields are read and validated (:func:`read_xyz`, raising
    :class:`PointCloudError`), then ``extractor.extract`` runs on the array;
    the time of reading is added to the result's timings as ``parse``.
    """
    import time

    t0 = time.perf_counter()
    xyz = read_xyz(msg, max_points=extractor.params.max_points)
    t1 = time.perf_counter()
    result = extractor.extract(xyz, sensor_origin=sensor_origin, camera_pose=camera_pose)
    result.timings = {"parse": t1 - t0, **result.timings}
    return result
