"""Hostile inputs that must be refused with bounded memory: built in a folder, each small on
disk (the tests and ``benchmarks/run.py bombs``).

The MCAP records are packed by hand from the MCAP specification (https://mcap.dev/spec),
independently of insproc's reader.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: the commands each bomb goes through
COMMANDS = ("run", "check", "inspect")
GIB2 = 2 * 1024**3


def _record(op: int, content: bytes) -> bytes:
    return struct.pack("<BQ", op, len(content)) + content


def _string(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def mcap_with_chunk(path: Path, compression: str, payload: bytes, declared_size: int,
                    crc: int = 0) -> Path:
    """An MCAP of a Header, one IMU schema and channel, one Chunk (its records ``payload``,
    compressed as given, declaring ``declared_size`` bytes uncompressed), DataEnd, Footer."""
    header = _record(0x01, _string("ros2") + _string("tests"))
    schema = _record(0x03, struct.pack("<H", 1) + _string("sensor_msgs/msg/Imu")
                     + _string("ros2msg") + struct.pack("<I", 0))
    channel = _record(0x04, struct.pack("<HH", 1, 1) + _string("/imu") + _string("cdr")
                      + struct.pack("<I", 0))
    chunk = _record(0x06, struct.pack("<QQQI", 0, 10**9, declared_size, crc)
                    + _string(compression) + struct.pack("<Q", len(payload)) + payload)
    data_end = _record(0x0F, struct.pack("<I", 0))
    footer = _record(0x02, struct.pack("<QQI", 0, 0, 0))
    path.write_bytes(MCAP_MAGIC + header + schema + channel + chunk + data_end + footer
                     + MCAP_MAGIC)
    return path


def gzip_of_blank_lines(path: Path, compressed_bytes: int = 1_000_000) -> Path:
    """A gzip file of ``compressed_bytes`` (members of 64 MiB of newlines each) that inflates
    to ~1000 times as many newlines."""
    member = zlib.compressobj(9, zlib.DEFLATED, 31)
    member = member.compress(b"\n" * (64 << 20)) + member.flush()
    path.write_bytes(member * max(1, compressed_bytes // len(member)))
    return path


def zstd_of_zeros(size: int) -> bytes:
    """Zstd frames (no content size in their headers) of ``size`` zero bytes in all."""
    import zstandard

    block = 64 << 20
    comp = zstandard.ZstdCompressor(level=1, write_content_size=False)
    frame = comp.compress(bytes(block))
    return frame * (size // block) + comp.compress(bytes(size % block))


def build(folder: Path) -> dict[str, Path]:
    """The bombs of the issue, by name: each must be refused (exit 2, one line)."""
    import lz4.frame

    folder.mkdir(parents=True, exist_ok=True)
    out = {"gzip_blank_lines": gzip_of_blank_lines(folder / "blank.csv.gz")}
    sparse = folder / "sparse.csv"
    with open(sparse, "wb") as fh:
        fh.truncate(GIB2)
    out["sparse_2gb"] = sparse
    fifo = folder / "fifo.csv"
    if not fifo.exists():
        os.mkfifo(fifo)
    out["fifo"] = fifo
    out["dev_zero"] = Path("/dev/zero")
    # an lz4 chunk that declares 2 GiB (its data are a few zeros)
    out["mcap_lz4_declares_2gb"] = mcap_with_chunk(
        folder / "declares.mcap", "lz4", lz4.frame.compress(bytes(1 << 16)), GIB2)
    # a zstd chunk that declares 1 MiB and inflates to 2 GiB
    out["mcap_zstd_inflates_2gb"] = mcap_with_chunk(
        folder / "inflates.mcap", "zstd", zstd_of_zeros(GIB2), 1 << 20)
    return out


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, byte offset, content length) of each record of an MCAP file."""
    out, pos = [], len(MCAP_MAGIC)
    while pos + 9 <= len(data) - len(MCAP_MAGIC):
        op, n = struct.unpack_from("<BQ", data, pos)
        out.append((op, pos, n))
        if op == 0x02:
            break
        pos += 9 + n
    return out


def chunk_messages(data: bytes, offset: int) -> int:
    """Messages in the (uncompressed or zstd) chunk record at ``offset``."""
    import zstandard

    body = offset + 9
    size, = struct.unpack_from("<Q", data, body + 16)
    (clen,) = struct.unpack_from("<I", data, body + 28)
    compression = data[body + 32:body + 32 + clen].decode()
    (m,) = struct.unpack_from("<Q", data, body + 32 + clen)
    payload = data[body + 40 + clen:body + 40 + clen + m]
    recs = zstandard.ZstdDecompressor().decompress(payload, max_output_size=size) \
        if compression == "zstd" else payload
    count, pos = 0, 0
    while pos + 9 <= len(recs):
        op, n = struct.unpack_from("<BQ", recs, pos)
        count += op == 0x05
        pos += 9 + n
    return count


def imu_mcap(path: Path, seconds: float = 60.0, rate_hz: float = 100.0) -> Path:
    """A level, static ROS 2 IMU log (FLU: gravity up the z axis, the Earth rate at 45 deg
    latitude, white noise of a consumer IMU) with 1 Hz GNSS fixes, zstd chunks of ~32 KiB."""
    import numpy as np

    from tests.mcap_helpers import imu_msg, navsat_msg, write_log

    rng = np.random.default_rng(7)
    t0 = 1.7e9
    n = int(seconds * rate_hz)
    omega_ie = 7.292115e-5
    w = np.array([omega_ie * np.cos(np.radians(45.0)), 0.0, omega_ie * np.sin(np.radians(45.0))])
    gyro = w + rng.normal(0.0, 2e-3, (n, 3))
    accel = np.array([0.0, 0.0, 9.806]) + rng.normal(0.0, 2e-2, (n, 3))
    imu = [(t0 + k / rate_hz, imu_msg(t0 + k / rate_hz, tuple(gyro[k]), tuple(accel[k])))
           for k in range(n)]
    gnss = [(t0 + k, navsat_msg(t0 + k, 45.0, 5.7, 100.0)) for k in range(int(seconds))]
    return write_log(path, {"/imu": ("sensor_msgs/msg/Imu", imu),
                            "/fix": ("sensor_msgs/msg/NavSatFix", gnss)},
                     compression="zstd", chunk_size=32 << 10)


def flip_in_chunk(path: Path, out: Path, which: int = 2) -> tuple[int, int]:
    """Copy ``path`` to ``out`` with one byte flipped inside the compressed data of its
    ``which``-th chunk: (offset of that chunk record, messages in it)."""
    data = bytearray(path.read_bytes())
    chunks = [(pos, n) for op, pos, n in records(bytes(data)) if op == 0x06]
    pos, n = chunks[which]
    messages = chunk_messages(bytes(data), pos)
    data[pos + 9 + n // 2] ^= 0x20
    out.write_bytes(bytes(data))
    return pos, messages


#: runs a command and prints its exit status and peak RSS [KiB]: a small process of its own,
#: since a child's ru_maxrss counts the RSS of the process it was forked from
_LAUNCHER = """
import resource, subprocess, sys
try:
    rc = subprocess.run(sys.argv[2:], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                        timeout=float(sys.argv[1])).returncode
except subprocess.TimeoutExpired:
    rc = "timeout"
print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def run_measured(args: list[str], cwd: Path, timeout_s: float = 60.0
                 ) -> tuple[int | None, str, float]:
    """(exit status, stderr, peak RSS [MB]) of ``python -m insproc.cli.main ARGS``, started
    by a small launcher process; the status is None when it was killed after ``timeout_s``."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-I", "-c", _LAUNCHER, str(timeout_s),
                           sys.executable, "-m", "insproc.cli.main", *args], cwd=cwd, env=env,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=timeout_s + 30)
    rc, peak_kib = proc.stdout.split()
    return (None if rc == "timeout" else int(rc)), proc.stderr, int(peak_kib) / 1024.0


def command(name: str, path: Path, out: Path) -> list[str]:
    """The arguments of ``insproc NAME`` (run, check, inspect) reading ``path``."""
    if name == "run":
        return ["run", "--imu", str(path), "-o", str(out), "--overwrite", "--no-plots",
                "--imu-grade", "consumer", "--init-pos", "45,5.7,100", "--init-att", "0,0,0"]
    if name == "check":
        return ["check", "--imu", str(path), "--imu-grade", "consumer"]
    return ["inspect", str(path)]


#: The most a bomb may add to its command's start-up [MB] before the refusal.
BOMB_MARGIN_MB = 50.0
_STARTUP: dict[str, float] = {}


def startup_mb(name: str, folder: Path) -> float:
    """Peak RSS [MB] of ``insproc NAME`` refusing a header-only CSV: the start-up, the imports
    and the reader, no data.  Shared libraries count with the pages the page cache holds
    around them (a freshly installed environment maps more of them), so a bomb's own cost is
    its peak above this."""
    if name not in _STARTUP:
        empty = folder / "header_only.csv"
        empty.write_text("time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n")
        rc, err, peak = run_measured(command(name, empty, folder / "out-startup"), folder)
        assert rc == 2, err
        _STARTUP[name] = peak
    return _STARTUP[name]


def assert_bounded(peak_mb: float, name: str, folder: Path, limit_mb: float = 200.0,
                   what: str = "") -> None:
    """A bomb's peak RSS within ``limit_mb``, or, where the start-up alone is already above
    ``limit_mb - BOMB_MARGIN_MB`` (an environment whose page cache maps more of the
    libraries), within :data:`BOMB_MARGIN_MB` of the start-up."""
    base = startup_mb(name, folder)
    bound = max(limit_mb, base + BOMB_MARGIN_MB)
    assert peak_mb <= bound, (f"{what}: peak RSS {peak_mb:.0f} MB, start-up {base:.0f} MB, "
                              f"bound {bound:.0f} MB")
