"""ROS 2 bags compressed per message (zstd): a normal one reads as the uncompressed bag, a
message that inflates to 300 MB is refused in one line naming the bag, the topic and the limit,
at a bounded peak RSS of `insproc run`, and all the messages together are bounded as well."""

from __future__ import annotations

import numpy as np
import pytest

import insproc.io.limits as limits
from insproc.errors import DataError
from insproc.io.rosbag_input import read_rosbag
from tests import bombs
from tests.rosbag_helpers import (mcap_messages, replace_first_message, write_ros2_bag,
                                  zstd_frame_of_repeated_byte)

BOMB_BYTES = 300 * 1024**2
PEAK_RSS_MB = 200.0


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("message_bombs")


@pytest.fixture(scope="module")
def messages(folder):
    return mcap_messages(bombs.imu_mcap(folder / "ok.mcap", seconds=20.0))


@pytest.fixture(scope="module")
def plain(folder, messages):
    return read_rosbag(write_ros2_bag(folder / "plain", messages)).imu


@pytest.fixture(scope="module")
def bomb(folder, messages):
    bag = write_ros2_bag(folder / "bomb", messages, compression="message")
    frame = zstd_frame_of_repeated_byte(BOMB_BYTES)
    assert len(frame) < 64 * 1024
    replace_first_message(bag, "/imu", frame)
    return bag


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_message_compressed_bag_reads_as_the_uncompressed_one(folder, messages, plain, storage):
    bag = write_ros2_bag(folder / f"msg_{storage}", messages, storage=storage,
                         compression="message")
    assert "compression_mode: message" in (bag / "metadata.yaml").read_text()
    imu = read_rosbag(bag).imu
    assert len(imu) == len(plain) == 2000
    for name in ("time", "gyro", "accel"):
        assert np.array_equal(getattr(imu, name), getattr(plain, name)), name


def test_message_that_inflates_to_300_mb_is_refused(bomb):
    with pytest.raises(DataError) as info:
        read_rosbag(bomb)
    text = info.value.message
    assert "topic /imu" in text and f"more than {limits.FLOOR_BYTES} bytes" in text, text
    assert info.value.source == str(bomb)


def test_message_of_many_frames_is_bounded_over_all_its_frames(folder, messages):
    bag = write_ros2_bag(folder / "frames", messages, compression="message")
    replace_first_message(bag, "/imu", bombs.zstd_of_zeros(BOMB_BYTES))   # 64 MiB frames
    with pytest.raises(DataError, match=f"topic /imu: .* more than {limits.FLOOR_BYTES} bytes"):
        read_rosbag(bag)


def test_large_and_multi_frame_messages_inflate_whole():
    """Below its limit a message is given whole, over the pieces it is inflated in and over
    its frames (as zstandard inflates it)."""
    import zstandard

    from insproc.io.rosbag_input import _zstd_inflater

    inflate = _zstd_inflater("bag", stored=10**6)
    rng = np.random.default_rng(1)
    text = rng.integers(0, 4, 3 * 1024**2, dtype=np.uint8).tobytes()      # > one piece
    one = zstandard.ZstdCompressor().compress(text)
    two = one + zstandard.ZstdCompressor().compress(b"tail")
    assert inflate(one, "/imu") == text
    assert inflate(two, "/imu") == zstandard.ZstdDecompressor().stream_reader(
        two, read_across_frames=True).read() == text + b"tail"
    with pytest.raises(DataError, match="cannot be decompressed"):
        inflate(one + b"junk", "/imu")
    with pytest.raises(DataError, match="truncated"):
        inflate(one[:-10], "/imu")


def test_all_messages_together_are_bounded(folder, messages):
    bag = write_ros2_bag(folder / "total", messages, compression="message")
    limits.set_max_bytes(20_000)             # above any one message, below their sum
    try:
        with pytest.raises(DataError, match="zstd messages inflate to more than 20000 bytes"):
            read_rosbag(bag)
    finally:
        limits.set_max_bytes(None)


def test_message_limit_applies_to_mcap_storage(folder, messages, monkeypatch):
    import insproc.io.mcap_stream as mcap_stream

    bag = write_ros2_bag(folder / "small_limit", messages, storage="mcap",
                         compression="message")
    monkeypatch.setattr(mcap_stream, "MAX_CHUNK_BYTES", 64)      # below one IMU message
    with pytest.raises(DataError, match=r"topic /(imu|fix): a zstd message .* more than 64 "):
        read_rosbag(bag)


def test_run_refuses_the_bomb_in_one_line_with_bounded_memory(bomb, folder):
    out = folder / "out-bomb"
    rc, err, peak_mb = bombs.run_measured(bombs.command("run", bomb, out), folder)
    assert rc is not None, "insproc run was still running after 60 s"
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("insproc: error: "), err
    assert "topic /imu" in lines[0] and bomb.name in lines[0], err
    assert f"more than {limits.FLOOR_BYTES} bytes" in lines[0], err
    bombs.assert_bounded(peak_mb, "run", folder, PEAK_RSS_MB, "ROS 2 message bomb")
    assert not (out / "run.json").exists()


def test_message_compressed_bag_refused_when_rosbags_cannot_be_bounded(folder, messages,
                                                                        monkeypatch):
    """A rosbags whose reader holds its storages otherwise: refused, not read unbounded."""
    from rosbags.rosbag2.reader import DirectoryReader

    bag = write_ros2_bag(folder / "other_rosbags", messages, compression="message")
    opened = DirectoryReader.open

    def open_(self):
        opened(self)
        self.storages = tuple(self.storages)

    monkeypatch.setattr(DirectoryReader, "open", open_)
    with pytest.raises(DataError, match="cannot be read with bounded memory"):
        read_rosbag(bag)
