"""
A small reader of Point Cloud Library PCD files (v0.5-0.7): ascii, binary and binary_compressed.

Written from the format's public description (header keywords, the three DATA
kinds, LZF for binary_compressed); no code of PCL or Open3D. Every field is
kept with its own type and count and so is the organization: the result is a
numpy structured array of shape (HEIGHT, WIDTH) for an organized cloud
(HEIGHT > 1) or (POINTS,) for an unorganized one, plus the VIEWPOINT.

Format facts used here:

* the header is text lines ``KEYWORD values...`` (``#`` starts a comment) in
  the order VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT,
  POINTS, DATA; COUNT, HEIGHT, VIEWPOINT and POINTS may be missing (defaults
  1, 1 with WIDTH = POINTS, identity, WIDTH * HEIGHT); the data start right
  after the DATA line;
* TYPE is F (float), I (signed) or U (unsigned) with SIZE 1, 2, 4 or 8 (F: 4 or 8);
* ``ascii``: one point per line, whitespace-separated values (``nan`` allowed);
  ``binary``: little-endian records, the fields packed point after point;
  ``binary_compressed``: two little-endian uint32 (compressed and
  uncompressed size) then LZF-compressed bytes which, decompressed, hold the
  fields one after another (all points' values of the first field, then the
  second, ...);
* a field named ``_`` is padding and is dropped.

Anything unreadable raises :class:`PCDError` (a ``ValueError``) with a
one-line message naming the file and the problem.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PCDError",
    "PCDCloud",
    "read_pcd",
    "write_pcd",
    "lzf_decompress",
    "lzf_store",
    "xyz_array",
    "pcd_files",
]

_TYPES = {
    ("F", 4): "<f4",
    ("F", 8): "<f8",
    ("I", 1): "i1",
    ("I", 2): "<i2",
    ("I", 4): "<i4",
    ("I", 8): "<i8",
    ("U", 1): "u1",
    ("U", 2): "<u2",
    ("U", 4): "<u4",
    ("U", 8): "<u8",
}
_KEYS = (
    "VERSION",
    "FIELDS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
    "DATA",
)
MAX_HEADER = 64 * 1024


class PCDError(ValueError):
    """An unreadable or unsupported PCD file (the message is one line)."""


@dataclass
class PCDCloud:
    """The contents of a PCD file."""

    points: np.ndarray  # structured array, (HEIGHT, WIDTH) if organized else (POINTS,)
    viewpoint: np.ndarray  # (7,) tx ty tz qw qx qy qz (the sensor pose in the cloud's frame)
    data_kind: str  # ascii / binary / binary_compressed
    version: str

    @property
    def organized(self) -> bool:
        return self.points.ndim == 2


def lzf_decompress(src: bytes, size: int) -> bytes:
    """
    Decompress LZF data (liblzf's format) to exactly ``size`` bytes.

    Raises PCDError if they are corrupt.

    A control byte below 32 starts a literal run of control + 1 bytes; above,
    its top 3 bits are a length (7 = one more length byte follows, added) and
    the low 5 bits with the next byte an offset back into the output: copy
    length + 2 bytes from offset + 1 bytes back (the copy may overlap itself).
    """
    out = bytearray()
    i, n = 0, len(src)
    try:
        while i < n:
            ctrl = src[i]
            i += 1
            if ctrl < 32:
                run = ctrl + 1
                if i + run > n:
                    raise PCDError("LZF literal run past the end of the data")
                out += src[i:i + run]
                i += run
                continue
            length = ctrl >> 5
            if length == 7:
                length += src[i]
                i += 1
            back = ((ctrl & 31) << 8) + src[i] + 1
            i += 1
            length += 2
            start = len(out) - back
            if start < 0:
                raise PCDError("LZF back reference before the start of the output")
            if back >= length:
                out += out[start:start + length]
            else:  # overlapping copy: the pattern repeats
                chunk = out[start:]
                reps = -(-length // back)
                out += (chunk * reps)[:length]
            if len(out) > size:
                raise PCDError("LZF data decompress to more bytes than the header says")
    except IndexError:
        raise PCDError("LZF data end in the middle of a code") from None
    if len(out) != size:
        raise PCDError(f"LZF data decompress to {len(out)} bytes, the header says {size}")
    return bytes(out)


def _header(raw: bytes, name: str):
    fields: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0 or end > MAX_HEADER:
            raise PCDError(
                f"{name}: no DATA line in the first {MAX_HEADER} bytes (not a PCD file?)"
            )
        try:
            line = raw[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise PCDError(f"{name}: the header is not ASCII text (not a PCD file?)") from None
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        if key not in _KEYS:
            raise PCDError(f"{name}: unknown header line {line[:40]!r} (not a PCD file?)")
        fields[key] = vals
        if key == "DATA":
            return fields, pos


def _ints(fields, key, name, n=None):
    try:
        vals = [int(v) for v in fields[key]]
    except ValueError:
        raise PCDError(f"{name}: {key} must be integers, got {' '.join(fields[key])!r}") from None
    if n is not None and len(vals) != n:
        raise PCDError(f"{name}: {key} has {len(vals)} values for {n} fields")
    return vals


def read_pcd(path, *, max_points: int = 50_000_000) -> PCDCloud:
    """
    Read a PCD file.

    See the module docstring. Raises :class:`PCDError` (one line) for anything else.
    """
    name = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise PCDError(f"{name}: cannot read: {exc.strerror or exc}") from None
    h, start = _header(raw, name)
    for key in ("FIELDS", "SIZE", "TYPE", "WIDTH"):
        if key not in h:
            raise PCDError(f"{name}: header has no {key} line")
    names = h["FIELDS"]
    if not names:
        raise PCDError(f"{name}: FIELDS is empty")
    sizes = _ints(h, "SIZE", name, len(names))
    types = h["TYPE"]
    if len(types) != len(names):
        raise PCDError(f"{name}: TYPE has {len(types)} values for {len(names)} fields")
    counts = _ints(h, "COUNT", name, len(names)) if "COUNT" in h else [1] * len(names)
    (width,) = _ints(h, "WIDTH", name, 1)
    (height,) = _ints(h, "HEIGHT", name, 1) if "HEIGHT" in h else (1,)
    (npts,) = _ints(h, "POINTS", name, 1) if "POINTS" in h else (width * height,)
    if width < 0 or height < 0 or npts != width * height:
        raise PCDError(f"{name}: POINTS {npts} is not WIDTH {width} x HEIGHT {height}")
    if npts > max_points:
        raise PCDError(f"{name}: {npts} points, more than the limit of {max_points}")
    try:
        viewpoint = np.array([float(v) for v in h.get("VIEWPOINT", "0 0 0 1 0 0 0".split())])
    except ValueError:
        viewpoint = np.zeros(0)
    if viewpoint.shape != (7,):
        raise PCDError(f"{name}: VIEWPOINT must be 7 numbers")
    dtypes = []
    for f, s, t, c in zip(names, sizes, types, counts):
        if (t, s) not in _TYPES:
            raise PCDError(f"{name}: field {f!r} has unsupported TYPE {t} with SIZE {s}")
        if c < 1:
            raise PCDError(f"{name}: field {f!r} has COUNT {c}")
        dtypes.append(np.dtype(_TYPES[t, s]))
    if len(set(n for n in names if n != "_")) != len([n for n in names if n != "_"]):
        raise PCDError(f"{name}: repeated field names in FIELDS")
    packed = np.dtype([
        (f"__pad{i}" if f == "_" else f, dt, (c,) if c > 1 else ())
        for i, (f, dt, c) in enumerate(zip(names, dtypes, counts))
    ])
    kind = h["DATA"][0].lower() if h["DATA"] else ""
    body = raw[start:]
    if kind == "ascii":
        arr = _read_ascii(body, packed, npts, name)
    elif kind == "binary":
        need = npts * packed.itemsize
        if len(body) < need:
            raise PCDError(
                f"{name}: truncated: binary data has {len(body)} bytes, {need} expected"
            )
        arr = np.frombuffer(body, dtype=packed, count=npts).copy()
    elif kind == "binary_compressed":
        if len(body) < 8:
            raise PCDError(f"{name}: truncated: no compressed-size words after DATA")
        csize, usize = (int(v) for v in np.frombuffer(body[:8], dtype="<u4"))
        need = npts * packed.itemsize
        if usize != need:
            raise PCDError(f"{name}: compressed data expand to {usize} bytes, {need} expected")
        if len(body) - 8 < csize:
            raise PCDError(
                f"{name}: truncated: compressed data has {len(body) - 8} of {csize} bytes"
            )
        try:
            flat = lzf_decompress(body[8:8 + csize], usize) if npts else b""
        except PCDError as exc:
            raise PCDError(f"{name}: corrupt compressed data: {exc}") from None
        arr = np.empty(npts, dtype=packed)
        off = 0
        for fname in packed.names:  # structure of arrays: one field after another
            sub = packed.fields[fname][0]
            nbytes = sub.itemsize * npts
            arr[fname] = np.frombuffer(
                flat, dtype=sub.base, count=npts * max(1, int(np.prod(sub.shape))), offset=off
            ).reshape((npts, *sub.shape))
            off += nbytes
    else:
        raise PCDError(
            f"{name}: unsupported DATA kind {' '.join(h['DATA'])!r} "
            "(ascii, binary and binary_compressed are read)"
        )
    keep = [f for f in packed.names if not f.startswith("__pad")]
    if len(keep) != len(packed.names):
        arr = np.ascontiguousarray(arr[keep])
        arr = arr.astype(np.dtype([(f, arr.dtype.fields[f][0]) for f in keep]))
    arr = arr.astype(arr.dtype.newbyteorder("="))
    if height > 1:
        arr = arr.reshape(height, width)
    version = h.get("VERSION", ["?"])[0]
    return PCDCloud(points=arr, viewpoint=viewpoint, data_kind=kind, version=version)


def _read_ascii(body: bytes, packed: np.dtype, npts: int, name: str) -> np.ndarray:
    per_point = sum(max(1, int(np.prod(packed.fields[f][0].shape))) for f in packed.names)
    try:
        tokens = body.decode("ascii").split()
    except UnicodeDecodeError:
        raise PCDError(f"{name}: ascii data contain non-ASCII bytes") from None
    if len(tokens) < npts * per_point:
        raise PCDError(
            f"{name}: truncated: ascii data have {len(tokens) // max(per_point, 1)} of {npts}"
            " points"
        )
    try:
        vals = np.array(tokens[: npts * per_point], dtype=np.float64).reshape(npts, per_point)
    except ValueError:
        raise PCDError(f"{name}: ascii data contain a value that is not a number") from None
    arr = np.empty(npts, dtype=packed)
    col = 0
    for f in packed.names:
        sub = packed.fields[f][0]
        c = max(1, int(np.prod(sub.shape)))
        v = vals[:, col:col + c]
        if sub.base.kind in "iu":
            with np.errstate(invalid="ignore"):
                v = np.where(np.isfinite(v), v, 0)
        arr[f] = v.reshape((npts, *sub.shape)).astype(sub.base)
        col += c
    return arr


def xyz_array(cloud: PCDCloud) -> np.ndarray:
    """
    Return the (..., 3) float32 x, y, z of a PCD cloud.

    PCDError if it has no float x, y and z fields.
    """
    names = cloud.points.dtype.names or ()
    missing = [a for a in "xyz" if a not in names]
    if missing:
        raise PCDError(f"cloud has no {', '.join(missing)} field (fields: {' '.join(names)})")
    out = np.empty(cloud.points.shape + (3,), dtype=np.float32)
    for i, a in enumerate("xyz"):
        if cloud.points.dtype.fields[a][0].shape:
            raise PCDError(f"field {a} has COUNT > 1")
        out[..., i] = cloud.points[a]
    return out


def pcd_files(path) -> list[str]:
    """
    Return a .pcd file, or the .pcd files of a folder in name order.

    PCDError if there are none.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        files = sorted(
            os.path.join(path, f) for f in os.listdir(path) if f.lower().endswith(".pcd")
        )
        if not files:
            raise PCDError(f"{path}: folder holds no .pcd file")
        return files
    if not os.path.exists(path):
        raise PCDError(f"{path}: no such file or folder")
    return [path]


_CODES = {"f": "F", "i": "I", "u": "U"}


def lzf_store(data: bytes) -> bytes:
    """
    Return valid LZF data for ``data`` made of literal runs only.

    No compression; what :func:`write_pcd` uses.
    """
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def write_pcd(
    path, points: np.ndarray, data: str = "binary", viewpoint=(0, 0, 0, 1, 0, 0, 0)
) -> None:
    """
    Write a structured array ((N,) or (H, W)) as a PCD v0.7 file.

    As ascii, binary or binary_compressed.

    binary_compressed is written with literal LZF runs only (readable by any
    PCD reader, not smaller): enough for tests and for re-saving a cloud.
    """
    arr = np.asarray(points)
    if arr.dtype.names is None or arr.ndim not in (1, 2):
        raise ValueError("write_pcd expects a structured array of shape (N,) or (H, W)")
    height, width = arr.shape if arr.ndim == 2 else (1, arr.shape[0])
    flat = arr.reshape(-1)
    names, sizes, types, counts = [], [], [], []
    for f in arr.dtype.names:
        sub = arr.dtype.fields[f][0]
        base = sub.base
        if base.kind not in _CODES:
            raise ValueError(f"field {f!r} has unsupported dtype {base}")
        names.append(f), sizes.append(str(base.itemsize)), types.append(_CODES[base.kind])
        counts.append(str(int(np.prod(sub.shape)) if sub.shape else 1))
    head = (
        f"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {' '.join(names)}\nSIZE"
        f" {' '.join(sizes)}\nTYPE {' '.join(types)}\nCOUNT {' '.join(counts)}\nWIDTH"
        f" {width}\nHEIGHT {height}\nVIEWPOINT {' '.join(str(v) for v in viewpoint)}\nPOINTS"
        f" {width * height}\nDATA {data}\n"
    ).encode("ascii")
    le = flat.astype(flat.dtype.newbyteorder("<"))
    if data == "binary":
        body = np.ascontiguousarray(le).tobytes()
    elif data == "binary_compressed":
        raw = b"".join(np.ascontiguousarray(le[f]).tobytes() for f in arr.dtype.names)
        comp = lzf_store(raw)
        body = np.array([len(comp), len(raw)], dtype="<u4").tobytes() + comp
    elif data == "ascii":
        cols = [
            np.asarray(flat[f], dtype=np.float64).reshape(len(flat), -1) for f in arr.dtype.names
        ]
        vals = np.concatenate(cols, axis=1) if cols else np.zeros((len(flat), 0))
        body = "".join(
            " ".join(repr(float(v)) if np.isfinite(v) else "nan" for v in row) + "\n"
            for row in vals
        ).encode("ascii")
    else:
        raise ValueError(f"unknown DATA kind {data!r}")
    with open(path, "wb") as fh:
        fh.write(head + body)
