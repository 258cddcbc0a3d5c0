"""Readers bounded by what a file can hold (insproc.io.limits, MCAP chunks): each hostile
input refused with a line naming the file and the limit, and the normal ones still read."""

from __future__ import annotations

import gzip
import io
import os
import sys
import zlib

import numpy as np
import pytest

import insproc.io.limits as limits
from insproc.errors import DataError
from insproc.io.csv import read_imu, write_imu
from insproc.io.mcap_input import McapOptions, read_mcap
from insproc.io.sniff import read_table
from insproc.timeseries import ImuData
from tests import bombs


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("bounded")


@pytest.fixture(scope="module")
def imu_csv(folder):
    """A 20 s, 100 Hz IMU log as CSV text."""
    n = 2000
    rng = np.random.default_rng(3)
    imu = ImuData(time=100.0 + np.arange(n) / 100.0, gyro=rng.normal(0, 1e-3, (n, 3)),
                  accel=np.array([0.0, 0.0, -9.8]) + rng.normal(0, 1e-2, (n, 3)), kind="rate")
    path = folder / "imu.csv"
    write_imu(imu, path)
    return path, imu


@pytest.fixture(scope="module")
def mcaps(folder):
    ok = bombs.imu_mcap(folder / "ok.mcap", seconds=20.0)
    flipped = folder / "flipped.mcap"
    offset, lost = bombs.flip_in_chunk(ok, flipped, which=2)
    return ok, flipped, offset, lost


def test_gzip_of_blank_lines_is_refused_after_a_bounded_read(folder):
    path = bombs.gzip_of_blank_lines(folder / "blank.csv.gz", 200_000)
    assert path.stat().st_size < 250_000
    for reader in (read_imu, read_table):
        with pytest.raises(DataError) as info:
            reader(path)
        assert "blank lines" in info.value.message and info.value.source == str(path)


def test_comment_lines_only_are_refused(folder):
    path = folder / "comments.csv.gz"
    path.write_bytes(gzip.compress(b"# a comment line of a log\n" * 200_000))
    with pytest.raises(DataError, match="no line of data"):
        read_imu(path)


def test_sparse_file_is_refused_before_reading(folder):
    path = folder / "sparse.csv"
    with open(path, "wb") as fh:
        fh.truncate(bombs.GIB2)
    st = os.stat(path)
    assert limits.on_disk_bytes(st) < 1 << 20          # the file system keeps it sparse
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert "sparse" in info.value.message and str(bombs.GIB2) in info.value.message


def test_log_followed_by_a_hole_is_refused_at_the_hole(folder, imu_csv):
    path = folder / "holed.csv"
    path.write_bytes(imu_csv[0].read_bytes())
    with open(path, "r+b") as fh:
        fh.truncate(bombs.GIB2)
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert "sparse" in info.value.message and "line 2002 is longer than" in info.value.message


@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "directory"])
def test_special_files_are_refused_without_opening(folder, kind):
    path = {"fifo": folder / "fifo.csv", "dev_zero": "/dev/zero", "directory": folder}[kind]
    if kind == "fifo" and not os.path.exists(path):
        os.mkfifo(path)
    with pytest.raises(DataError) as info:               # a FIFO opened would block here
        read_imu(path)
    word = {"fifo": "FIFO", "dev_zero": "character device", "directory": "directory"}[kind]
    assert word in info.value.message


def test_zeros_on_standard_input_end_at_the_line_limit(monkeypatch):
    stream = io.BytesIO(bytes(3 * limits.MAX_LINE_BYTES))
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(stream))
    with pytest.raises(DataError, match="longer than"):
        read_imu("-")
    assert stream.tell() <= 2 * limits.MAX_LINE_BYTES + (1 << 20)


def test_ratio_to_the_compressed_size(folder, imu_csv, monkeypatch):
    """200 x the compressed bytes: a repetitive log refused, a real one read."""
    monkeypatch.setattr(limits, "FLOOR_BYTES", 1 << 20)
    header = imu_csv[0].read_bytes().split(b"\n", 1)[0]
    bomb = folder / "repeat.csv.gz"
    rows = b"".join(b"%d,0,0,0,0,0,-9.8\n" % k for k in range(10))
    bomb.write_bytes(gzip.compress(header + b"\n" + rows * 400_000, 9))
    stored = limits.on_disk_bytes(os.stat(bomb))
    assert 200 * stored < len(rows) * 400_000            # it inflates to 64 MiB
    with pytest.raises(DataError) as info:
        read_imu(bomb)
    assert f"exceed the limit of {200 * stored} bytes" in info.value.message
    real = folder / "imu.csv.gz"
    real.write_bytes(gzip.compress(imu_csv[0].read_bytes()))
    np.testing.assert_array_equal(read_imu(real).gyro, imu_csv[1].gyro)


def test_ceiling_from_the_environment(imu_csv, monkeypatch):
    path, _ = imu_csv
    monkeypatch.setenv(limits.ENV_MAX_BYTES, "4k")
    assert limits.max_input_bytes() == 4096
    with pytest.raises(DataError, match="input.max_bytes"):
        read_imu(path)
    monkeypatch.setenv(limits.ENV_MAX_BYTES, "lots")
    with pytest.raises(DataError, match=limits.ENV_MAX_BYTES):
        read_imu(path)
    monkeypatch.delenv(limits.ENV_MAX_BYTES)
    limits.set_max_bytes(4096)
    try:
        with pytest.raises(DataError, match="input.max_bytes"):
            read_imu(path)
    finally:
        limits.set_max_bytes(None)
    assert len(read_imu(path)) == 2000


def test_zstd_text_is_read_and_a_zstd_bomb_bounded(folder, imu_csv):
    import zstandard

    path = folder / "imu.csv.zst"
    path.write_bytes(zstandard.ZstdCompressor().compress(imu_csv[0].read_bytes()))
    np.testing.assert_array_equal(read_imu(path).accel, imu_csv[1].accel)
    bomb = folder / "zeros.csv.zst"
    bomb.write_bytes(bombs.zstd_of_zeros(256 << 20))
    with pytest.raises(DataError, match="longer than"):
        read_imu(bomb)


def test_mcap_chunk_declaring_2_gib_is_refused_before_decompressing(folder):
    import lz4.frame

    path = bombs.mcap_with_chunk(folder / "declares.mcap", "lz4",
                                 lz4.frame.compress(bytes(1000)), bombs.GIB2)
    with pytest.raises(DataError) as info:
        read_mcap(path)
    assert "declares 2147483648 bytes" in info.value.message and "byte 115" in info.value.message


def test_mcap_chunk_inflating_past_its_size_leaves_nothing(folder):
    path = bombs.mcap_with_chunk(folder / "inflates.mcap", "zstd",
                                 bombs.zstd_of_zeros(256 << 20), 1 << 20)
    with pytest.raises(DataError) as info:
        read_mcap(path, McapOptions(required=("imu",)))
    assert "corrupt chunk" in info.value.message and "inflates to more than" in info.value.message


def test_flipped_byte_drops_the_chunk_and_says_where(mcaps):
    ok, flipped, offset, lost = mcaps
    good = read_mcap(ok)
    bad = read_mcap(flipped)
    assert [c["offset"] for c in bad.info["corrupt_chunks"]] == [offset]
    dropped = len(good.imu) + len(good.gnss) - len(bad.imu) - len(bad.gnss)
    assert dropped == lost > 0                          # the messages of that chunk only
    drops = {**bad.info["imu"]["dropped"], **bad.info["gnss"]["dropped"]}
    assert set(drops) == {f"corrupt_chunk_at_byte_{offset}"}
    kept = np.isin(good.imu.time, bad.imu.time)
    np.testing.assert_array_equal(good.imu.gyro[kept], bad.imu.gyro)


def test_crc_checked_in_an_uncompressed_chunk(folder):
    """The same records with a wrong CRC: corrupt; with CRC 0 (not written): read."""
    from tests.mcap_helpers import imu_msg

    msg = imu_msg(1.7e9, (0.0, 0.0, 0.0), (0.0, 0.0, 9.8))
    import struct

    record = struct.pack("<BQ", 0x05, 22 + len(msg)) + struct.pack("<HIQQ", 1, 0, 1, 1) + msg
    crc = zlib.crc32(record)
    good = bombs.mcap_with_chunk(folder / "crc_ok.mcap", "", record, len(record), crc)
    assert len(read_mcap(good).imu) == 1
    unchecked = bombs.mcap_with_chunk(folder / "crc_0.mcap", "", record, len(record), 0)
    assert len(read_mcap(unchecked).imu) == 1
    wrong = bombs.mcap_with_chunk(folder / "crc_bad.mcap", "", record, len(record), crc ^ 1)
    with pytest.raises(DataError, match="CRC-32"):
        read_mcap(wrong, McapOptions(required=("imu",)))


def test_ros2_bag_compressed_per_file_bounded(folder, mcaps):
    """A file-compressed ROS 2 bag reads as its MCAP; its storage file swapped for a zstd
    bomb is refused before rosbags inflates it to disk."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    from insproc.io.rosbag_input import read_rosbag
    from tests.rosbag_helpers import mcap_messages, stores

    ok, *_ = mcaps
    _, ros2 = stores()
    bag = folder / "bag_zstd"
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
    with w:
        conns = {}
        for topic, mtype, t, data in mcap_messages(ok):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, mtype, typestore=ros2)
            w.write(conns[topic], t, data)
    assert len(read_rosbag(bag).imu) == len(read_mcap(ok).imu)
    storage = next(bag.glob("*.zstd"))
    storage.write_bytes(bombs.zstd_of_zeros(bombs.GIB2))
    with pytest.raises(DataError, match="inflates to more than"):
        read_rosbag(bag)


def test_ros1_chunks_inflate_to_a_bounded_size(folder, mcaps, monkeypatch):
    import insproc.io.mcap_stream as mcap_stream
    from insproc.io.rosbag_input import read_rosbag
    from tests.rosbag_helpers import mcap_messages, write_ros1_bag

    ok, *_ = mcaps
    for codec in ("bz2", "lz4"):
        bag = write_ros1_bag(folder / f"{codec}.bag", mcap_messages(ok), compression=codec)
        assert len(read_rosbag(bag).imu) == len(read_mcap(ok).imu)
        monkeypatch.setattr(mcap_stream, "MAX_CHUNK_BYTES", 4096)   # below one chunk
        with pytest.raises(DataError, match="inflates to more than 4096 bytes"):
            read_rosbag(bag)
        monkeypatch.undo()


def test_mcap_record_larger_than_a_chunk_is_refused_unread(folder, monkeypatch):
    import insproc.io.mcap_stream as mcap_stream

    path = bombs.mcap_with_chunk(folder / "big_chunk.mcap", "", bytes(200_000), 200_000)
    monkeypatch.setattr(mcap_stream, "MAX_CHUNK_BYTES", 1000)
    with pytest.raises(DataError) as info:
        read_mcap(path)
    assert "the chunk at byte 115 holds" in info.value.message
