"""The hostile inputs: mutations of a small clean simulated log, configs, MCAPs, gzip files,
output folders and batch manifests, each with the class a demanding user expects.

Classes (of ``insproc run``; ``insproc check`` must agree):

``refuse``
    exit 2, one ``insproc: error:`` line naming the file, nothing written.
``repair``
    exit 1, one ``insproc: warning:`` line per kind of record left out or bridged, a complete
    result set.
``clean``
    exit 0, no finding: the input is odd in form only (a byte-order mark, CRLF, gzip).

A case may accept more than one class where a demanding user would accept either (a shuffled
file sorted with a warning, or refused).  Every case builds its files in its own folder with
:func:`Case.build` and names what it runs in an :class:`Invocation`.
"""

from __future__ import annotations

import gzip
import random
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

REFUSE, REPAIR, CLEAN = "refuse", "repair", "clean"
ANY = (REFUSE, REPAIR, CLEAN)
SENSORS = ("imu", "gnss", "mag")


def base_inputs(folder: Path, **files: Path | None) -> list[str]:
    """The input options of run and check for the logs of ``folder`` (``imu=...`` etc.
    replace one; ``None`` leaves it out)."""
    args: list[str] = []
    for sensor in SENSORS:
        path = files.get(sensor, folder / f"{sensor}.csv")
        if path is not None:
            args += [f"--{sensor}", str(path)]
    return args + ["--imu-grade", "tactical"]


@dataclass
class Invocation:
    """What a case runs.

    Attributes
    ----------
    inputs
        The arguments run and check share (CONFIG and input options).
    out
        run's output folder (``-o``).
    run_extra
        Arguments of run only (``--overwrite``, ``--truth``, ...).
    inspect
        Arguments of ``insproc inspect`` (the IMU log, maybe ``--gnss``), or None.
    validate
        A config for ``insproc config validate``, or None.
    batch
        For a batch case: the arguments after ``batch`` (then run and check are not used).
    names
        A fragment the error line of a refusal must contain (the file's name), or a tuple of
        fragments of which it must contain one.
    """

    inputs: list[str]
    out: Path
    run_extra: list[str] = field(default_factory=list)
    inspect: list[str] | None = None
    validate: Path | None = None
    batch: list[str] | None = None
    names: str | tuple[str, ...] | None = None


@dataclass(frozen=True)
class Case:
    """One hostile input.

    ``xfail`` maps an aspect (``run``, ``check``, ``inspect``, ``validate``) to the reason it
    fails today (strict: when it is fixed the test turns red and the entry is removed).
    """

    id: str
    expect: tuple[str, ...]
    build: Callable[["Ctx"], Invocation]
    xfail: dict = field(default_factory=dict)
    #: False where run's verdict depends on more than the inputs check reads (the output
    #: folder): check then need not agree with run.
    agree: bool = True


class Ctx:
    """The folder of one case and the clean logs to build it from."""

    def __init__(self, folder: Path, sim: Path, clean_out: Path) -> None:
        self.d, self.sim, self.clean_out = folder, sim, clean_out
        self.out = folder / "out"

    def lines(self, sensor: str) -> list[str]:
        return (self.sim / f"{sensor}.csv").read_text().splitlines()

    def copy_all(self, skip: tuple[str, ...] = ()) -> None:
        for sensor in SENSORS:
            if sensor not in skip and not (self.d / f"{sensor}.csv").exists():
                shutil.copy(self.sim / f"{sensor}.csv", self.d / f"{sensor}.csv")

    def write(self, name: str, data: bytes | str) -> Path:
        path = self.d / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            data = data.encode()
        path.write_bytes(data)
        return path

    def logs(self, **files) -> Invocation:
        """Run and check on the case folder's logs, with ``files`` in place of some."""
        self.copy_all(skip=tuple(files))
        imu = files.get("imu", self.d / "imu.csv")
        gnss = files.get("gnss", self.d / "gnss.csv")
        return Invocation(inputs=base_inputs(self.d, **files), out=self.out,
                          inspect=[str(imu)] + (["--gnss", str(gnss)] if gnss else []))


# ------------------------------------------------------------------------------------------
# CSV mutations: (header, rows) -> bytes


def _join(header: str, rows: list[str], eol: str = "\n") -> bytes:
    return (eol.join([header, *rows]) + eol).encode()


def _cells(row: str) -> list[str]:
    return row.split(",")


def _mid(rows: list[str]) -> int:
    return len(rows) // 2


def _with_row(rows: list[str], k: int, row: str) -> list[str]:
    return rows[:k] + [row] + rows[k + 1:]


def m_truncated_last(h, rows):
    data = _join(h, rows)
    return data[: len(data) - len(rows[-1]) // 2 - 1]


def m_short_row(h, rows):
    k = _mid(rows)
    return _join(h, _with_row(rows, k, ",".join(_cells(rows[k])[:-1])))


def m_long_row(h, rows):
    k = _mid(rows)
    return _join(h, _with_row(rows, k, rows[k] + ",1.5"))


def m_text_cell(h, rows):
    k = _mid(rows)
    c = _cells(rows[k])
    c[1] = "abc"
    return _join(h, _with_row(rows, k, ",".join(c)))


def m_bom(h, rows):
    return b"\xef\xbb\xbf" + _join(h, rows)


def m_crlf(h, rows):
    return _join(h, rows, "\r\n")


def m_cr_only(h, rows):
    return _join(h, rows, "\r")


def m_header_only(h, rows):
    return (h + "\n").encode()


def m_empty(h, rows):
    return b""


def m_garbage_file(h, rows):
    return random.Random(5).randbytes(4096)


def m_garbage_line(h, rows):
    k = _mid(rows)
    data = _join(h, rows[:k]) + random.Random(6).randbytes(40).replace(b"\n", b"x") + b"\n"
    return data + _join(h, rows[k + 1:])[len(h) + 1:]


def m_nul_bytes(h, rows):
    k = _mid(rows)
    return _join(h, _with_row(rows, k, rows[k][:5] + "\x00\x00" + rows[k][5:]))


def m_huge_line(h, rows):
    k = _mid(rows)
    return _join(h, _with_row(rows, k, rows[k][:4] + "7" * 2_000_000 + "," + rows[k]))


def _cell_value(value: str):
    def mutate(h, rows):
        k = _mid(rows)
        c = _cells(rows[k])
        c[2] = value
        return _join(h, _with_row(rows, k, ",".join(c)))
    return mutate


def m_stamp_1e300(h, rows):
    c = _cells(rows[-1])
    c[0] = "1e300"
    return _join(h, rows[:-1] + [",".join(c)])


def m_stamp_1e300_mid(h, rows):
    k = _mid(rows)
    c = _cells(rows[k])
    c[0] = "1e300"
    return _join(h, _with_row(rows, k, ",".join(c)))


def m_stamp_negative_mid(h, rows):
    k = _mid(rows)
    c = _cells(rows[k])
    c[0] = "-1e9"
    return _join(h, _with_row(rows, k, ",".join(c)))


def m_time_wraps(h, rows):
    """A tick counter that wraps every 12 s."""
    def wrap(r):
        c = _cells(r)
        c[0] = repr(round(float(c[0]) % 12.0, 9))
        return ",".join(c)
    return _join(h, [wrap(r) for r in rows])


def m_duplicated(h, rows):
    k = _mid(rows)
    return _join(h, rows[:k + 1] + [rows[k]] + rows[k + 1:])


def m_backward(h, rows):
    k = _mid(rows)
    rows = list(rows)
    rows[k], rows[k + 1] = rows[k + 1], rows[k]
    return _join(h, rows)


def m_unsorted(h, rows):
    rows = list(rows)
    random.Random(7).shuffle(rows)
    return _join(h, rows)


def _delimiter(d: str):
    def mutate(h, rows):
        return _join(h.replace(",", d), [r.replace(",", d) for r in rows])
    return mutate


def m_missing_column(h, rows):
    def drop(line):
        c = _cells(line)
        return ",".join(c[:1] + c[2:])
    return _join(drop(h), [drop(r) for r in rows])


def m_blank_lines(h, rows):
    k = _mid(rows)
    return _join(h, rows[:k] + ["", "   "] + rows[k:])


def m_comment_lines(h, rows):
    k = _mid(rows)
    return _join(h, rows[:k] + ["# operator note: bump"] + rows[k:])


def m_time_step_back(h, rows):
    """A logger reset: the second half's stamps restart 5 s earlier."""
    k = _mid(rows)
    def shift(r):
        c = _cells(r)
        c[0] = repr(float(c[0]) - 5.0)
        return ",".join(c)
    return _join(h, rows[:k] + [shift(r) for r in rows[k:]])


def m_time_gap_3h(h, rows):
    k = _mid(rows)
    def shift(r):
        c = _cells(r)
        c[0] = repr(float(c[0]) + 3 * 3600.0)
        return ",".join(c)
    return _join(h, rows[:k] + [shift(r) for r in rows[k:]])


#: name -> (mutation, {sensor: expected classes}); a single tuple applies to every sensor.
CSV_MUTATIONS: dict[str, tuple[Callable, dict | tuple]] = {
    "truncated-last-line": (m_truncated_last, (REPAIR,)),
    "short-row": (m_short_row, (REPAIR,)),
    "long-row": (m_long_row, (REPAIR,)),
    "text-in-number": (m_text_cell, (REPAIR,)),
    "bom": (m_bom, (CLEAN,)),
    "crlf": (m_crlf, (CLEAN,)),
    "cr-only": (m_cr_only, (CLEAN, REFUSE)),
    "header-only": (m_header_only, (REFUSE,)),
    "empty-file": (m_empty, (REFUSE,)),
    "binary-garbage": (m_garbage_file, (REFUSE,)),
    "garbage-line": (m_garbage_line, (REPAIR,)),
    "nul-bytes": (m_nul_bytes, (REPAIR,)),
    "huge-line": (m_huge_line, (REPAIR, REFUSE)),
    "nan-cell": (_cell_value("nan"), (REPAIR,)),
    "inf-cell": (_cell_value("inf"), (REPAIR,)),
    "1e308-cell": (_cell_value("1e308"), (REPAIR,)),
    "stamp-1e300": (m_stamp_1e300, (REPAIR,)),
    "stamp-1e300-mid": (m_stamp_1e300_mid, (REPAIR,)),
    "stamp-negative-mid": (m_stamp_negative_mid, (REPAIR,)),
    "time-wraps": (m_time_wraps, (REPAIR,)),
    "duplicated-time": (m_duplicated, (REPAIR,)),
    "backward-time": (m_backward, (REPAIR,)),
    "unsorted": (m_unsorted, (REPAIR, REFUSE)),
    "semicolons": (_delimiter(";"), (CLEAN, REFUSE)),
    "tabs": (_delimiter("\t"), (CLEAN, REFUSE)),
    "missing-column": (m_missing_column, (REFUSE,)),
    "blank-lines": (m_blank_lines, (CLEAN, REPAIR)),
    "comment-line": (m_comment_lines, (CLEAN, REPAIR)),
    "time-steps-back": (m_time_step_back, (REPAIR,)),
    "time-gap-3h": (m_time_gap_3h, (REPAIR, REFUSE)),
}


def csv_case(sensor: str, name: str) -> Case:
    mutate, expect = CSV_MUTATIONS[name]
    if isinstance(expect, dict):
        expect = expect[sensor]

    def build(ctx: Ctx) -> Invocation:
        lines = ctx.lines(sensor)
        path = ctx.write(f"{sensor}.csv", mutate(lines[0], lines[1:]))
        inv = ctx.logs(**{sensor: path})
        inv.names = f"{sensor}.csv" + LINE_OF_REFUSAL.get(name, "")
        if sensor == "mag":
            inv.inspect = None
        return inv

    return Case(f"{sensor}-{name}", tuple(expect), build)


#: Where a refusal of a CSV mutation must point: the header line (a missing column).
LINE_OF_REFUSAL = {"missing-column": ":1:", "binary-garbage": ":1:"}


# ------------------------------------------------------------------------------------------
# gzip


def gzip_case(sensor: str, damage: str, expect: tuple[str, ...]) -> Case:
    def build(ctx: Ctx) -> Invocation:
        data = (ctx.sim / f"{sensor}.csv").read_bytes()
        if damage == "ok":
            raw = gzip.compress(data, mtime=0)
        elif damage == "truncated":
            raw = gzip.compress(data, mtime=0)
            raw = raw[: len(raw) * 2 // 3]
        elif damage == "not-gzip":         # plain text under a .gz name
            raw = data
        elif damage == "garbage":
            raw = random.Random(9).randbytes(4096)
        elif damage == "empty-lines":         # a small bomb: 20 MB of newlines
            raw = gzip.compress(b"\n" * 20_000_000, mtime=0)
        path = ctx.write(f"{sensor}.csv.gz", raw)
        inv = ctx.logs(**{sensor: path})
        inv.names = f"{sensor}.csv.gz"
        if sensor == "mag":
            inv.inspect = None
        return inv

    return Case(f"{sensor}-gzip-{damage}", expect, build)


# ------------------------------------------------------------------------------------------
# units and physics (the IMU, GNSS and magnetometer columns)


def _table(ctx: Ctx, sensor: str) -> tuple[list[str], list[list[float]]]:
    lines = ctx.lines(sensor)
    return lines[0].split(","), [[float(v) for v in r.split(",")] for r in lines[1:]]


def _fmt(header: list[str], rows: list[list[float]]) -> str:
    return "\n".join([",".join(header)] + [",".join(repr(v) for v in r) for r in rows]) + "\n"


def table_case(sensor: str, name: str, expect: tuple[str, ...],
               change: Callable[[list[str], list[list[float]]], list[list[float]]]) -> Case:
    def build(ctx: Ctx) -> Invocation:
        header, rows = _table(ctx, sensor)
        path = ctx.write(f"{sensor}.csv", _fmt(header, change(header, rows)))
        inv = ctx.logs(**{sensor: path})
        inv.names = f"{sensor}.csv"
        if sensor == "mag":
            inv.inspect = None
        return inv

    return Case(f"{sensor}-{name}", expect, build)


def _scale(columns: tuple[str, ...], factor: float):
    def change(header, rows):
        idx = [header.index(c) for c in columns]
        return [[v * factor if i in idx else v for i, v in enumerate(r)] for r in rows]
    return change


def _set(columns: tuple[str, ...], value: float, rows_sel=slice(None)):
    def change(header, rows):
        idx = [header.index(c) for c in columns]
        out = [list(r) for r in rows]
        for r in out[rows_sel]:
            for i in idx:
                r[i] = value
        return out
    return change


def _shift_time(dt: float):
    def change(header, rows):
        return [[r[0] + dt, *r[1:]] for r in rows]
    return change


ACCEL = ("accel_x", "accel_y", "accel_z")
GYRO = ("gyro_x", "gyro_y", "gyro_z")
SIGMAS = ("sigma_n", "sigma_e", "sigma_d")
MAGS = ("mag_x", "mag_y", "mag_z")

UNIT_CASES = [
    table_case("imu", "accel-in-g", (REFUSE,), _scale(ACCEL, 1 / 9.80665)),
    table_case("imu", "gyro-in-deg-per-s", (REFUSE,), _scale(GYRO, 57.29577951308232)),
    table_case("imu", "time-in-ns", (REFUSE, REPAIR), _scale(("time",), 1e9)),
    table_case("imu", "time-in-ms", (REFUSE, REPAIR), _scale(("time",), 1e3)),
    table_case("imu", "1-hz", (REFUSE, REPAIR), lambda h, rows: rows[::100]),
    table_case("imu", "all-zeros", (REFUSE,),
               lambda h, rows: [[r[0]] + [0.0] * (len(r) - 1) for r in rows]),
    table_case("imu", "constant-values", (REPAIR, REFUSE),
               lambda h, rows: [[r[0], *rows[0][1:]] for r in rows]),
    table_case("imu", "one-row", (REFUSE,), lambda h, rows: rows[:1]),
    table_case("imu", "two-rows", (REFUSE,), lambda h, rows: rows[:2]),
    table_case("imu", "all-same-time", (REFUSE,), lambda h, rows: [[0.0, *r[1:]] for r in rows]),
    table_case("imu", "accel-nan-column", (REFUSE,), _set(("accel_x",), float("nan"))),
    table_case("gnss", "negative-sigmas", (REFUSE,), _set(SIGMAS, -0.5)),
    table_case("gnss", "one-negative-sigma", (REPAIR, REFUSE),
               _set(("sigma_n",), -0.5, slice(5, 6))),
    table_case("gnss", "zero-sigmas", (REFUSE, REPAIR), _set(SIGMAS, 0.0)),
    table_case("gnss", "outside-imu-span", (REFUSE,), _shift_time(1000.0)),
    table_case("gnss", "one-row", ANY, lambda h, rows: rows[:1]),
    table_case("gnss", "latitude-beyond-90", (REFUSE, REPAIR), _set(("lat",), 95.0, slice(3, 4))),
    table_case("gnss", "sigma-1e300", (REFUSE, REPAIR), _set(SIGMAS, 1e300)),
    table_case("mag", "all-zeros", (REFUSE, REPAIR), _set(MAGS, 0.0)),
    table_case("mag", "in-nanotesla", (REFUSE, REPAIR), _scale(MAGS, 1000.0)),
    table_case("mag", "outside-imu-span", (REFUSE, REPAIR), _shift_time(1000.0)),
]


def _common_time_shift(dt: float, expect: tuple[str, ...], name: str) -> Case:
    """Every log shifted by the same ``dt`` (a clock base such as GPS seconds of week)."""
    def build(ctx: Ctx) -> Invocation:
        files = {}
        for sensor in SENSORS:
            header, rows = _table(ctx, sensor)
            files[sensor] = ctx.write(f"{sensor}.csv", _fmt(header, _shift_time(dt)(header, rows)))
        inv = ctx.logs(**files)
        inv.names = "imu.csv"
        return inv

    return Case(name, expect, build)


TIME_BASE_CASES = [
    _common_time_shift(345_600.0, (CLEAN,), "all-gps-seconds-of-week"),
    _common_time_shift(1.7e9, (CLEAN,), "all-unix-time"),
    _common_time_shift(-50.0, (CLEAN,), "all-negative-time"),
]


def special_case(name: str, make: Callable[[Ctx], Path]) -> Case:
    """An input that is not a regular file: refused, never read without end or waited on."""
    def build(ctx: Ctx) -> Invocation:
        path = make(ctx)
        inv = ctx.logs(imu=path)
        inv.inspect = [str(path)]
        inv.names = str(path)
        return inv

    return Case(f"imu-{name}", (REFUSE,), build)


def _fifo(ctx: Ctx) -> Path:
    import os

    path = ctx.d / "imu.csv"
    os.mkfifo(path)
    return path


SPECIAL_CASES = [
    special_case("fifo-without-writer", _fifo),
    special_case("dev-zero", lambda ctx: Path("/dev/zero")),
    special_case("dev-null", lambda ctx: Path("/dev/null")),
]


# ------------------------------------------------------------------------------------------
# YAML run configs


def config_case(name: str, text: str | bytes | Callable[[Ctx], str], expect=(REFUSE,),
                line: int | None = None, validate: bool = True,
                names: str | tuple[str, ...] | None = None) -> Case:
    """A run config; ``validate``: `config validate` must refuse it when run does (False
    where the refusal needs what the command line may add, such as the IMU log)."""
    def build(ctx: Ctx) -> Invocation:
        ctx.copy_all()
        body = text(ctx) if callable(text) else text
        cfg = ctx.write("config.yaml", body)
        return Invocation(inputs=[str(cfg)], out=ctx.out, validate=cfg if validate else None,
                          names=names or ("config.yaml" if line is None else f"config.yaml:{line}"))

    return Case(f"config-{name}", expect, build)


GOOD_HEAD = "imu: {file: imu.csv, grade: tactical}\ngnss: {file: gnss.csv}\n"
BOMB = ("a: &a [x, x, x, x, x, x, x, x, x, x]\n"
        + "".join(f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n"
                  for p, c in zip("abcdefgh", "bcdefghi")))

CONFIG_CASES = [
    config_case("good", GOOD_HEAD, (CLEAN,)),
    config_case("not-a-mapping", "- imu.csv\n- gnss.csv\n"),
    config_case("a-scalar", "just some text\n"),
    config_case("empty", "", validate=False, names=("config.yaml", "imu.file")),
    config_case("unknown-key", GOOD_HEAD + "filter:\n  autotnue: true\n", line=4),
    config_case("unknown-section", GOOD_HEAD + "gnsss: {file: gnss.csv}\n", line=3),
    config_case("wrong-type", GOOD_HEAD + "output: {rate: fast}\n", line=3),
    config_case("list-for-number", GOOD_HEAD + "output: {rate: [1, 2]}\n", line=3),
    config_case("negative-rate", GOOD_HEAD + "output: {rate: -5}\n", line=3),
    config_case("nan-rate", GOOD_HEAD + "output: {rate: .nan}\n", line=3),
    config_case("imu-file-is-folder", "imu: {file: ., grade: tactical}\ngnss: {file: gnss.csv}\n",
                names=("config.yaml:1", "config-imu-file-is-folder")),
    config_case("imu-file-missing", "imu: {file: nope.csv, grade: tactical}\n",
                names=("config.yaml:1", "nope.csv")),
    config_case("output-escapes", GOOD_HEAD + "output: {dir: ../../escaped}\n", line=3),
    config_case("alias-bomb", BOMB),
    config_case("python-tag", GOOD_HEAD + "x: !!python/object/apply:os.system ['touch pwned']\n",
                line=3),
    config_case("duplicate-keys", GOOD_HEAD + "imu: {file: gnss.csv}\n", line=3),
    config_case("10mb-string", GOOD_HEAD.replace("tactical", "t" * 10_000_000)),
    config_case("deep-nesting", GOOD_HEAD + "filter: " + "[" * 5000 + "]" * 5000 + "\n"),
    config_case("not-utf8", GOOD_HEAD.encode() + b"# \xff\xfe caf\xe9\n"),
    config_case("tab-indent", GOOD_HEAD + "filter:\n\tautotune: true\n"),
    config_case("binary", random.Random(8).randbytes(2048)),
    config_case("unknown-grade", "imu: {file: imu.csv, grade: superb}\ngnss: {file: gnss.csv}\n",
                line=1),
]


# ------------------------------------------------------------------------------------------
# MCAP


def _mcap(ctx: Ctx, name: str = "log.mcap") -> Path:
    from click.testing import CliRunner

    from insproc.cli.main import cli

    path = ctx.d / name
    res = CliRunner().invoke(cli, ["convert", str(ctx.sim / "imu.csv"), str(ctx.sim / "gnss.csv"),
                                   str(path)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return path


def mcap_case(damage: str, expect: tuple[str, ...]) -> Case:
    def build(ctx: Ctx) -> Invocation:
        if damage == "empty-imu-channel":
            from tests.mcap_helpers import navsat_msg, write_log

            path = write_log(ctx.d / "log.mcap", {
                "/imu/data": ("sensor_msgs/msg/Imu", []),
                "/fix": ("sensor_msgs/msg/NavSatFix",
                         [(float(t), navsat_msg(float(t), 45.0, 7.0, 250.0, cov_type=2))
                          for t in range(20)])})
        else:
            path = _mcap(ctx)
            data = bytearray(path.read_bytes())
            if damage == "truncated":
                data = data[: len(data) // 2]
            elif damage == "wrong-magic":
                data[1:5] = b"MCAQ"
            elif damage == "flipped-byte":       # inside the first chunk's records
                data[len(data) // 4] ^= 0x55
            elif damage == "magic-only":
                data = data[:8]
            path.write_bytes(bytes(data))
        return Invocation(inputs=[str(path), "--imu-grade", "tactical"], out=ctx.out,
                          inspect=[str(path)], names="log.mcap")

    return Case(f"mcap-{damage}", expect, build)


MCAP_CASES = [
    mcap_case("intact", (CLEAN,)),
    mcap_case("truncated", (REFUSE,)),
    mcap_case("wrong-magic", (REFUSE,)),
    mcap_case("flipped-byte", (REFUSE, REPAIR)),
    mcap_case("magic-only", (REFUSE,)),
    mcap_case("empty-imu-channel", (REFUSE,)),
]


# ------------------------------------------------------------------------------------------
# output folders


def output_case(name: str, expect: tuple[str, ...], prepare: Callable[[Ctx], Invocation]) -> Case:
    return Case(f"output-{name}", expect, prepare, agree=False)


def _out_is_file(ctx):
    inv = ctx.logs()
    ctx.write("out", "not a folder\n")
    inv.names = "out"
    return inv


def _out_parent_is_file(ctx):
    inv = ctx.logs()
    ctx.write("blocker", "a file\n")
    inv.out = ctx.d / "blocker" / "out"
    inv.names = "blocker"
    return inv


def _out_exists_no_overwrite(ctx):
    inv = ctx.logs()
    shutil.copytree(ctx.clean_out, ctx.out)
    inv.names = "out"
    return inv


def _out_overwrite_ok(ctx):
    inv = ctx.logs()
    shutil.copytree(ctx.clean_out, ctx.out)
    inv.run_extra = ["--overwrite"]
    return inv


def _imu_inside_out(ctx):
    ctx.out.mkdir()
    imu = ctx.out / "states.csv"
    shutil.copy(ctx.sim / "imu.csv", imu)
    inv = ctx.logs(imu=imu)
    inv.run_extra = ["--overwrite"]
    inv.names = "states.csv"
    return inv


def _imu_named_like_output(ctx):
    ctx.out.mkdir()
    imu = ctx.out / "trajectory.csv"
    shutil.copy(ctx.sim / "imu.csv", imu)
    inv = ctx.logs(imu=imu)
    inv.run_extra = ["--overwrite"]
    inv.names = "trajectory.csv"
    return inv


def _truth_inside_out(ctx):
    inv = ctx.logs()
    shutil.copytree(ctx.clean_out, ctx.out)
    inv.run_extra = ["--overwrite", "--truth", str(ctx.out / "trajectory.csv")]
    inv.names = "trajectory.csv"
    return inv


def _out_is_dev_null(ctx):
    inv = ctx.logs()
    inv.out = Path("/dev/null")
    inv.names = "/dev/null"
    return inv


def _out_is_input_folder(ctx):
    inv = ctx.logs()
    inv.out = ctx.d
    inv.run_extra = ["--overwrite"]
    inv.names = "imu.csv"
    return inv


OUTPUT_CASES = [
    output_case("is-a-file", (REFUSE,), _out_is_file),
    output_case("parent-is-a-file", (REFUSE,), _out_parent_is_file),
    output_case("exists-without-overwrite", (REFUSE,), _out_exists_no_overwrite),
    output_case("overwrite-earlier-run", (CLEAN,), _out_overwrite_ok),
    output_case("imu-inside-with-overwrite", (REFUSE,), _imu_inside_out),
    output_case("imu-named-trajectory-inside", (REFUSE,), _imu_named_like_output),
    output_case("truth-inside-with-overwrite", (REFUSE,), _truth_inside_out),
    output_case("is-dev-null", (REFUSE,), _out_is_dev_null),
    output_case("is-the-input-folder", (REFUSE,), _out_is_input_folder),
]


# ------------------------------------------------------------------------------------------
# command-line values


def cli_case(name: str, extra: list[str], expect=(REFUSE,), names: str | None = None) -> Case:
    def build(ctx: Ctx) -> Invocation:
        inv = ctx.logs()
        inv.inputs += extra
        inv.names = names
        return inv

    return Case(f"cli-{name}", expect, build)


CLI_CASES = [
    cli_case("unknown-grade", ["--imu-grade", "superb"], names="superb"),
    cli_case("init-pos-two-values", ["--init-pos", "45,7"], names="init-pos"),
    cli_case("init-pos-text", ["--init-pos", "north,east,up"], names="init-pos"),
    cli_case("window-outside-log", ["--start", "500", "--end", "600"]),
    cli_case("window-reversed", ["--start", "15", "--end", "5"]),
    cli_case("output-rate-zero", ["--output-rate", "0"], names="output-rate"),
    cli_case("unknown-platform", ["--platform", "spaceship"], names="spaceship"),
    cli_case("imu-is-folder", ["--imu", "."], names="cli-imu-is-folder"),
]


# ------------------------------------------------------------------------------------------
# batch manifests


def batch_case(name: str, expect: tuple[str, ...], manifest: Callable[[Ctx], str],
               names: str = "manifest.yaml") -> Case:
    def build(ctx: Ctx) -> Invocation:
        ctx.copy_all()
        path = ctx.write("manifest.yaml", manifest(ctx))
        return Invocation(inputs=[], out=ctx.out, names=names,
                          batch=[str(path), "-o", str(ctx.out), "--jobs", "1", "--no-plots"])

    return Case(f"batch-{name}", expect, build)


def _log(name: str) -> str:
    return "{name: " + name + ", imu: $D/imu.csv, gnss: $D/gnss.csv}"


def _manifest(*entries: str) -> Callable[[Ctx], str]:
    """A manifest of ``entries`` (``$D``: the case folder) under the base config."""
    def text(ctx: Ctx) -> str:
        rows = ["  - " + e.replace("$D", str(ctx.d)) for e in entries]
        return f"config: {ctx.d}/base.yaml\nlogs:\n" + "\n".join(rows) + "\n"
    return text


def _with_base(text: Callable[[Ctx], str]) -> Callable[[Ctx], str]:
    def make(ctx: Ctx) -> str:
        ctx.write("base.yaml", "imu: {grade: tactical}\n")
        return text(ctx)
    return make


BATCH_CASES = [
    batch_case("good", (CLEAN,), _with_base(_manifest(_log("a")))),
    batch_case("missing-log", (REPAIR, REFUSE), _with_base(_manifest(
        _log("a"), "{name: b, imu: $D/nope.csv}")), names="nope.csv"),
    batch_case("name-escapes", (REFUSE,), _with_base(_manifest("{name: ../../etc, imu: $D/imu.csv}"))),
    batch_case("absolute-name", (REFUSE,), _with_base(_manifest("{name: /tmp/x, imu: $D/imu.csv}"))),
    batch_case("duplicate-names", (REFUSE,), _with_base(_manifest(
        _log("a"), _log("a")))),
    batch_case("not-a-mapping", (REFUSE,), lambda ctx: "- a\n- b\n"),
    batch_case("no-logs", (REFUSE,), _with_base(lambda ctx: "logs: []\n")),
]


# ------------------------------------------------------------------------------------------


def all_cases() -> list[Case]:
    cases = [csv_case(s, name) for s in SENSORS for name in CSV_MUTATIONS]
    cases += [gzip_case(s, damage, expect) for s in SENSORS for damage, expect in
              [("ok", (CLEAN,)), ("truncated", (REFUSE, REPAIR)), ("not-gzip", (CLEAN, REFUSE)),
               ("garbage", (REFUSE,)), ("empty-lines", (REFUSE,))]]
    cases += UNIT_CASES + SPECIAL_CASES + TIME_BASE_CASES + CONFIG_CASES + MCAP_CASES + OUTPUT_CASES + CLI_CASES
    cases += BATCH_CASES
    ids = [c.id for c in cases]
    assert len(ids) == len(set(ids)), "case ids must be unique"
    return _with_xfails(cases)


# ------------------------------------------------------------------------------------------
# What fails today, by cause (strict xfails: a fix turns the test red; then remove the entry).

_WARN_EXIT_0 = ("run exits 0 after an 'insproc: warning:' line saying records were left out "
                "(incomplete line, GNSS outlier, mag_field: severity warning in "
                "insproc/integrity/guard.py input_summaries; the exit status follows only "
                "severity error, insproc/cli/common.py finish_with_findings)")
_CHECK_WARNS = "check exits 1 on it where run exits 0"
_SILENT = "run exits 0 with nothing on stderr although {}"

XFAILS: dict[str, dict[str, str]] = {

}


def _with_xfails(cases: list[Case]) -> list[Case]:
    from dataclasses import replace

    unknown = set(XFAILS) - {c.id for c in cases}
    assert not unknown, f"xfails of no case: {unknown}"
    return [replace(c, xfail=XFAILS[c.id]) if c.id in XFAILS else c for c in cases]
