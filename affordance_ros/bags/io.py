"""
Writing and reading rosbag2 bags (MCAP storage, metadata version 9) with rosbags; no rclpy.

Everything that can go wrong with a bag raises a :class:`BagError` subclass
whose message names the bag and says what to do; the nodes print it and exit
non-zero instead of crashing with a traceback.

Message types are resolved in rosbags' ROS 2 Jazzy typestore; a type missing
from it is generated from the installed ``share/<package>/msg/<Type>.msg``
definitions (every message package installed from the ROS wheels ships them).
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Iterator, Sequence

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.errors import WriterError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

BAG_VERSION = 9  # what ROS 2 Jazzy's rosbag2 writes and reads
STORAGE = StoragePlugin.MCAP
COMPRESSIONS = ("zstd", "none")  # zstd = MCAP chunk compression (rosbag2's zstd storage presets)


class BagError(Exception):
    """A bag cannot be written or read; the message says which and why."""


class BagNotFoundError(BagError):
    pass


class BagExistsError(BagError):
    pass


class CorruptBagError(BagError):
    """Truncated or damaged storage file, missing or unreadable metadata."""


class UnknownMessageTypeError(BagError):
    """A message type that is neither importable here nor defined by an installed .msg file."""


class BagFormatError(BagError):
    """Readable, but not a format this package plays (e.g. a newer metadata version)."""


# --- message types -----------------------------------------------------------------------------

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:(msg)/)?([A-Za-z][A-Za-z0-9_]*)$")


def normalize_type(msgtype: str) -> str:
    """``std_msgs/String`` or ``std_msgs/msg/String`` -> ``std_msgs/msg/String``."""
    m = _TYPE_RE.match(msgtype.strip())
    if not m:
        raise UnknownMessageTypeError(
            f"{msgtype!r} is not a message type name (expected package/msg/Type)"
        )
    return f"{m.group(1)}/msg/{m.group(3)}"


@lru_cache(maxsize=1)
def typestore():
    """Return the shared ROS 2 Jazzy typestore; types generated from .msg files are added to it."""
    return get_typestore(Stores.ROS2_JAZZY)


def _share_dirs(package: str) -> list[Path]:
    dirs = []
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            dirs.append(Path(get_package_share_directory(package)))
        except (
            PackageNotFoundError,
            ValueError,
            LookupError,
            OSError,
        ):  # OSError: no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    for prefix in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        if prefix:
            dirs.append(Path(prefix) / "share" / package)
    return dirs


def find_msg_file(msgtype: str) -> Path | None:
    pkg, _, name = normalize_type(msgtype).split("/")
    for d in _share_dirs(pkg):
        if (d / "msg" / f"{name}.msg").is_file():
            return d / "msg" / f"{name}.msg"
    return None


def ensure_type(msgtype: str) -> str:
    """
    Make ``msgtype`` (and what it references) known to :func:`typestore`.

    Returns its normalized name.
    """
    name = normalize_type(msgtype)
    store = typestore()
    for _ in range(200):  # one round per missing referenced type
        if name not in store.fielddefs:
            _register_from_msg_file(name)
        try:
            store.generate_msgdef(name, ros_version=2)
            store.hash_rihs01(name)
            return name
        except KeyError as exc:  # a referenced type is missing
            missing = str(exc.args[0]) if exc.args else ""
            if missing in store.fielddefs or not _TYPE_RE.match(missing):
                raise UnknownMessageTypeError(
                    f"message type {name}: cannot resolve its definition ({exc})"
                ) from None
            _register_from_msg_file(normalize_type(missing), referenced_by=name)
    raise UnknownMessageTypeError(f"message type {name}: too many nested types")


def _register_from_msg_file(name: str, referenced_by: str | None = None) -> None:
    path = find_msg_file(name)
    if path is None:
        via = f" (referenced by {referenced_by})" if referenced_by else ""
        pkg = name.split("/")[0]
        raise UnknownMessageTypeError(
            f"unknown message type {name}{via}: not in rosbags' ROS 2 Jazzy typestore and no"
            f" {pkg}/msg/{name.split('/')[-1]}.msg is installed; install the package that"
            " defines it"
        )
    try:
        typestore().register(get_types_from_msg(path.read_text(encoding="utf-8"), name))
    except Exception as exc:  # rosbags raises its own parse errors
        raise UnknownMessageTypeError(f"message type {name}: cannot parse {path}: {exc}") from None


def type_hash(msgtype: str) -> str:
    """Return the RIHS01 type description hash, as rosbag2 stores it."""
    return typestore().hash_rihs01(ensure_type(msgtype))


def import_msg_class(msgtype: str):
    """Return the generated Python class (``std_msgs/msg/String`` -> ``std_msgs.msg.String``)."""
    pkg, sub, name = normalize_type(msgtype).split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{sub}"), name)
    except (ImportError, AttributeError):
        raise UnknownMessageTypeError(
            f"unknown message type {pkg}/{sub}/{name}: the Python module {pkg}.{sub} has no {name}"
            " in this environment; install the package that defines it"
        ) from None


# --- writing ----------------------------------------------------------------------------------


class BagWriter:
    """
    A rosbag2 bag (MCAP storage, metadata version 9) being written.

    >>> with BagWriter("out") as bag:
    ...     conn = bag.add_topic("/chatter", "std_msgs/msg/String", qos=[...])
    ...     bag.write(conn, stamp_ns, serialized_bytes)
    """

    def __init__(self, path, compression: str = "zstd", custom_data: dict | None = None):
        self.path = Path(path).expanduser()
        if compression not in COMPRESSIONS:
            raise BagError(
                f"compression {compression!r}: expected one of {', '.join(COMPRESSIONS)}"
            )
        if self.path.exists():
            raise BagExistsError(
                f"{self.path} exists already; choose another output (bags are never overwritten)"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGE)
        if compression == "zstd":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in (custom_data or {}).items():
            self._writer.set_custom_data(str(k), str(v))
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f"{self.path}: cannot create the bag: {exc}") from None
        self.topics: dict[str, object] = {}
        self.message_count = 0
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()):
        """
        Register a topic.

        ``qos`` = the publishers' offered profiles.  Returns the connection to write to.
        """
        if topic in self.topics:
            raise BagError(f"{self.path}: topic {topic} added twice")
        name = ensure_type(msgtype)
        conn = self._writer.add_connection(
            topic, name, typestore=typestore(), offered_qos_profiles=list(qos)
        )
        self.topics[topic] = conn
        return conn

    def write(self, conn, stamp_ns: int, data: bytes) -> None:
        self._writer.write(conn, int(stamp_ns), data)
        self.message_count += 1

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except (WriterError, OSError) as exc:
            raise BagError(f"{self.path}: closing the bag failed: {exc}") from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# --- reading ----------------------------------------------------------------------------------


@dataclass
class TopicInfo:
    name: str
    msgtype: str
    message_count: int
    qos: list = field(default_factory=list)  # offered_qos_profiles (rosbags Qos)
    type_hash: str = ""
    connections: list = field(default_factory=list)


@dataclass
class BagInfo:
    path: Path
    version: int
    storage: str
    files: list
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict  # name -> TopicInfo
    compression: str
    ros_distro: str | None

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def summary(self) -> str:
        lines = [
            f"{self.path}: rosbag2 v{self.version}, {self.storage}, {self.message_count} messages,"
            f" {self.duration_ns / 1e9:.3f} s"
        ]
        from .qos import describe

        for t in self.topics.values():
            lines.append(
                f"  {t.name} ({t.msgtype}): {t.message_count} messages, {describe(t.qos)}"
            )
        return "\n".join(lines)


def bag_dir(path) -> Path:
    """
    Return the bag directory for ``path``.

    That is the directory itself, or the parent of one of its storage files.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise BagNotFoundError(f"{p}: no such bag (expected a directory with metadata.yaml)")
    if p.is_file():
        if (p.parent / "metadata.yaml").is_file():
            return p.parent
        raise CorruptBagError(
            f"{p}: no metadata.yaml next to it: the recording was not closed cleanly "
            "(recorder killed?) or this is not a rosbag2 bag"
        )
    if not (p / "metadata.yaml").is_file():
        hint = (
            " (it holds storage files: the recorder was probably killed before closing the bag)"
            if any(p.glob("*.mcap")) or any(p.glob("*.db3"))
            else ""
        )
        raise CorruptBagError(f"{p}: not a rosbag2 bag: no metadata.yaml{hint}")
    return p


def _load_metadata(path: Path) -> dict:
    import yaml

    try:
        data = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        meta = dict(data["rosbag2_bagfile_information"])
        meta["version"] = int(meta["version"])
        return meta
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise CorruptBagError(
            f"{path}/metadata.yaml: unreadable rosbag2 metadata ({type(exc).__name__}: {exc})"
        ) from None


def _reader_error(path: Path, exc: Exception) -> CorruptBagError:
    return CorruptBagError(
        f"{path}: the bag is truncated or corrupt and cannot be read ({type(exc).__name__}: {exc})"
    )


# What the storage readers raise on damaged files: rosbags wraps most in ReaderError, but
# decompressors (zstd, lz4), struct and the mcap library raise their own.  Any of them while
# reading = a damaged bag.
READ_ERRORS = (Exception,)


class BagReader:
    """
    An open bag: :attr:`info` and :meth:`messages`.

    Damage surfaces as :class:`CorruptBagError`.
    """

    def __init__(self, path):
        self.path = bag_dir(path)
        meta = _load_metadata(self.path)
        version = meta["version"]
        if version > BAG_VERSION:
            raise BagFormatError(
                f"{self.path}: rosbag2 metadata version {version} is newer than this reader "
                f"supports ({BAG_VERSION}, ROS 2 Jazzy)"
            )
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except READ_ERRORS as exc:
            raise _reader_error(self.path, exc) from None
        r = self._reader
        topics: dict[str, TopicInfo] = {}
        for c in r.connections:
            t = topics.get(c.topic)
            if t is None:
                t = topics[c.topic] = TopicInfo(
                    c.topic, c.msgtype, 0, list(c.ext.offered_qos_profiles), c.digest
                )
            elif t.msgtype != c.msgtype:
                self.close()
                raise BagFormatError(
                    f"{self.path}: topic {c.topic} has two types ({t.msgtype}, {c.msgtype})"
                )
            t.message_count += c.msgcount
            t.connections.append(c)
        count = r.message_count
        self.info = BagInfo(
            self.path,
            version,
            str(meta.get("storage_identifier", "?")),
            list(meta.get("relative_file_paths") or []),
            r.start_time if count else 0,
            (r.end_time - 1) if count else 0,
            count,
            topics,
            str(meta.get("compression_mode") or ""),
            meta.get("ros_distro"),
        )

    def messages(
        self, topics: Sequence[str] | None = None, start_ns: int | None = None
    ) -> Iterator[tuple[TopicInfo, int, bytes]]:
        """
        Yield ``(topic, stamp_ns, serialized bytes)`` in stamp order.

        Optionally only some topics / from a stamp.
        """
        infos = self.info.topics if topics is None else {n: self.info.topics[n] for n in topics}
        by_conn = {c.id: t for t in infos.values() for c in t.connections}
        conns = [c for t in infos.values() for c in t.connections]
        if not conns:
            return
        try:
            for conn, stamp, data in self._reader.messages(connections=conns, start=start_ns):
                yield by_conn[conn.id], stamp, data
        except READ_ERRORS as exc:
            raise _reader_error(self.path, exc) from None

    def close(self) -> None:
        try:
            self._reader.close()
        except READ_ERRORS:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def bag_info(path) -> BagInfo:
    with BagReader(path) as r:
        return r.info


def read_messages(path, topics: Sequence[str] | None = None) -> list[tuple[str, str, int, bytes]]:
    """Every message as ``(topic, type, stamp_ns, bytes)``: small bags and tests."""
    with BagReader(path) as r:
        return [(t.name, t.msgtype, stamp, bytes(data)) for t, stamp, data in r.messages(topics)]


def check_types(info: BagInfo, topics: Sequence[str] | None = None) -> dict[str, object]:
    """
    Return the Python message class of every (selected) topic.

    UnknownMessageTypeError lists every unknown one.
    """
    classes, problems = {}, []
    for name in (info.topics if topics is None else topics):
        t = info.topics[name]
        try:
            classes[name] = import_msg_class(t.msgtype)
        except UnknownMessageTypeError as exc:
            problems.append(f"{name}: {exc}")
    if problems:
        raise UnknownMessageTypeError(f"{info.path}: cannot replay " + "; ".join(problems))
    return classes


def mcap_files(path) -> list[Path]:
    d = bag_dir(path)
    return sorted(d.glob("*.mcap"))


def mcap_summary(path) -> dict:
    """
    Count the messages per topic of every storage file with the ``mcap`` library (not rosbags).

    Returns ``{topic: (schema name, count)}``.  Also checks the chunk CRCs.  A second, independent
    reader of the same files: what Foxglove and rosbag2's own MCAP plugin use.
    """
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    for f in mcap_files(path):
        try:
            with open(f, "rb") as fh:
                reader = make_reader(fh, validate_crcs=True)
                header = reader.get_header()
                if header.profile != "ros2":
                    raise BagFormatError(f"{f}: MCAP profile {header.profile!r}, expected 'ros2'")
                for schema, channel, _message in reader.iter_messages():
                    entry = out.setdefault(channel.topic, [schema.name if schema else "", 0])
                    entry[1] += 1
        except BagError:
            raise
        except READ_ERRORS as exc:
            raise _reader_error(f, exc) from None
    return {k: (v[0], v[1]) for k, v in out.items()}
