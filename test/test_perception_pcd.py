"""
The PCD reader.

The three DATA kinds, every field and the organization kept, and one-line errors.
"""

from pathlib import Path

import numpy as np
import pytest

from affordance_ros.perception.pcd import (
    PCDError,
    lzf_decompress,
    lzf_store,
    pcd_files,
    read_pcd,
    write_pcd,
    xyz_array,
)

REAL = Path(__file__).parent / "data" / "real"
CLOUDS = sorted(REAL.glob("*.pcd"))


def small_cloud():
    dt = np.dtype([
        ("x", "<f4"),
        ("y", "<f4"),
        ("z", "<f4"),
        ("rgba", "<u4"),
        ("label", "<i2"),
        ("normal", "<f8", (3,)),
    ])
    rng = np.random.default_rng(0)
    arr = np.zeros((3, 4), dtype=dt)
    for f in ("x", "y", "z"):
        arr[f] = rng.normal(size=(3, 4))
    arr["z"][0, 1] = np.nan
    arr["rgba"] = rng.integers(0, 2**32, size=(3, 4), dtype=np.uint64).astype(np.uint32)
    arr["label"] = rng.integers(-300, 300, size=(3, 4))
    arr["normal"] = rng.normal(size=(3, 4, 3))
    return arr


def same(a, b):
    assert a.dtype.names == b.dtype.names and a.shape == b.shape
    for f in a.dtype.names:
        assert a.dtype.fields[f][0] == b.dtype.fields[f][0], f
        np.testing.assert_array_equal(a[f], b[f], err_msg=f)


@pytest.mark.parametrize("kind", ["ascii", "binary", "binary_compressed"])
def test_round_trip_keeps_every_field_and_the_organization(tmp_path, kind):
    arr = small_cloud()
    write_pcd(tmp_path / "c.pcd", arr, data=kind, viewpoint=(1, 2, 3, 0, 1, 0, 0))
    cloud = read_pcd(tmp_path / "c.pcd")
    assert cloud.organized and cloud.data_kind == kind
    same(cloud.points, arr)
    np.testing.assert_array_equal(cloud.viewpoint, [1, 2, 3, 0, 1, 0, 0])
    flat = read_pcd_after(tmp_path, arr.reshape(-1), kind)
    assert not flat.organized and flat.points.shape == (12,)


def read_pcd_after(tmp_path, arr, kind):
    write_pcd(tmp_path / "u.pcd", arr, data=kind)
    return read_pcd(tmp_path / "u.pcd")


def test_lzf_back_references_including_overlapping_copies():
    # literal "abc", then copy 3 from 3 back ("abc"), then an overlapping copy of 7 from 1 back
    # ("ccccccc"), then a long copy (length byte) of 9 + 7 + 2 = 18 bytes from 4 back
    src = (
        bytes([2])
        + b"abc"
        + bytes([(1 << 5) | 0, 2])
        + bytes([(5 << 5) | 0, 0])
        + bytes([(7 << 5) | 0, 9, 3])
    )
    expect = bytearray(b"abcabc" + b"c" * 7)
    for _ in range(18):
        expect.append(expect[-4])
    assert lzf_decompress(src, len(expect)) == bytes(expect)
    assert lzf_decompress(lzf_store(b"hello world" * 10), 110) == b"hello world" * 10
    with pytest.raises(PCDError, match="before the start"):
        lzf_decompress(bytes([(1 << 5) | 0, 5]), 3)
    with pytest.raises(PCDError, match="end"):
        lzf_decompress(bytes([5]) + b"ab", 6)
    with pytest.raises(PCDError, match="bytes, the header says"):
        lzf_decompress(lzf_store(b"abc"), 4)


@pytest.mark.parametrize("path", CLOUDS, ids=lambda p: p.name)
def test_shipped_clouds_read_as_open3d_reads_them(path):
    import open3d as o3d

    cloud = read_pcd(path)
    assert cloud.points.shape == (480, 640) and cloud.data_kind == "binary_compressed"
    assert cloud.points.dtype.names[:3] == ("x", "y", "z") and len(cloud.points.dtype.names) == 4
    xyz = xyz_array(cloud)
    ref = np.asarray(
        o3d.io.read_point_cloud(
            str(path), remove_nan_points=False, remove_infinite_points=False
        ).points
    ).reshape(480, 640, 3)
    np.testing.assert_array_equal(np.isnan(xyz), np.isnan(ref))
    ok = np.isfinite(ref)
    np.testing.assert_array_equal(xyz[ok], ref[ok].astype(np.float32))
    assert 0.7 < np.mean(np.isfinite(xyz[..., 2])) < 0.95


def test_shipped_cloud_survives_rewriting_in_every_kind(tmp_path):
    cloud = read_pcd(REAL / "frame_20121214T142255.814212.pcd")
    part = cloud.points[::8, ::8]
    for kind in ("ascii", "binary", "binary_compressed"):
        write_pcd(tmp_path / f"{kind}.pcd", part, data=kind)
        same(read_pcd(tmp_path / f"{kind}.pcd").points, part)


def test_padding_fields_are_dropped(tmp_path):
    head = (
        "VERSION 0.7\nFIELDS x _ y z\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT"
        " 1\nPOINTS 2\nDATA ascii\n1 9 2 3\n4 9 5 6\n"
    )
    (tmp_path / "p.pcd").write_text(head)
    cloud = read_pcd(tmp_path / "p.pcd")
    assert cloud.points.dtype.names == ("x", "y", "z")
    np.testing.assert_array_equal(xyz_array(cloud), [[1, 2, 3], [4, 5, 6]])


HEADER = (
    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n"
)


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("empty", b"", "no DATA line"),
        ("not pcd", b"\x89PNG\r\n\x1a\n" + bytes(100), "not ASCII|unknown header"),
        (
            "unknown kind",
            (HEADER + "DATA binary_lz4\n").encode() + bytes(24),
            "unsupported DATA kind 'binary_lz4'",
        ),
        (
            "truncated binary",
            (HEADER + "DATA binary\n").encode() + bytes(20),
            "truncated: binary data has 20 bytes, 24",
        ),
        (
            "truncated ascii",
            (HEADER + "DATA ascii\n1 2 3\n").encode(),
            "truncated: ascii data have 1 of 2",
        ),
        ("bad number", (HEADER + "DATA ascii\n1 2 3\n4 five 6\n").encode(), "not a number"),
        (
            "points mismatch",
            HEADER.replace("POINTS 2", "POINTS 3").encode() + b"DATA ascii\n",
            "POINTS 3 is not WIDTH",
        ),
        (
            "bad type",
            HEADER.replace("TYPE F F F", "TYPE F F Q").encode() + b"DATA ascii\n",
            "unsupported TYPE Q",
        ),
        (
            "size count",
            HEADER.replace("SIZE 4 4 4", "SIZE 4 4").encode() + b"DATA ascii\n",
            "SIZE has 2 values",
        ),
        (
            "no fields",
            HEADER.replace("FIELDS x y z\n", "").encode() + b"DATA ascii\n",
            "no FIELDS line",
        ),
    ],
)
def test_bad_files_raise_one_line_errors(tmp_path, name, content, message):
    path = tmp_path / "bad.pcd"
    path.write_bytes(content)
    with pytest.raises(PCDError, match=message) as err:
        read_pcd(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_truncated_compressed_file(tmp_path):
    raw = (REAL / "office1.pcd").read_bytes()
    path = tmp_path / "cut.pcd"
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(PCDError, match="truncated: compressed data has"):
        read_pcd(path)
    corrupt = bytearray(raw)
    start = raw.index(b"DATA binary_compressed\n") + len("DATA binary_compressed\n") + 8
    corrupt[start:start + 200] = (
        bytes([0xFF]) * 200
    )  # back references before the start of the output
    path.write_bytes(bytes(corrupt))
    with pytest.raises(PCDError, match="corrupt compressed data"):
        read_pcd(path)


def test_missing_files_and_fields(tmp_path):
    with pytest.raises(PCDError, match="no such file or folder"):
        pcd_files(tmp_path / "nothing.pcd")
    with pytest.raises(PCDError, match="holds no .pcd file"):
        pcd_files(tmp_path)
    with pytest.raises(PCDError, match="cannot read"):
        read_pcd(tmp_path / "nothing.pcd")
    arr = np.zeros(3, dtype=[("x", "<f4"), ("y", "<f4"), ("intensity", "<f4")])
    write_pcd(tmp_path / "b.pcd", arr)
    write_pcd(tmp_path / "a.pcd", small_cloud())
    assert [Path(p).name for p in pcd_files(tmp_path)] == ["a.pcd", "b.pcd"]
    with pytest.raises(PCDError, match="no z field"):
        xyz_array(read_pcd(tmp_path / "b.pcd"))
