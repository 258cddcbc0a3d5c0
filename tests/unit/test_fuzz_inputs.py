"""Robustness: no input makes insproc crash.

Property-based fuzzing (hypothesis, derandomized: the same cases on every run) of the CSV
readers, the tolerant readers and input checks of ``insproc check``, the column maps, the
YAML config loader and, end to end, ``insproc check``, ``insproc config validate`` and
``insproc run`` through click's CliRunner.  Inputs: truncated files, garbage bytes, huge
values, wrong types, empty columns, mixed delimiters, byte-order marks, CRLF and CR line
endings, gzip, YAML tags, anchors and deep nesting; arbitrary numbers (NaN, infinities,
subnormals, 1e308) straight into the input checks.  Every case must end in a result or in
one InsprocError whose text is a single line (exit status 2 on the command line); any other
exception fails the test.  2,300 cases in total.
"""

from __future__ import annotations

import gzip
import string

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from insproc.cli.main import cli
from insproc.errors import InsprocError
from insproc.io import csv as csv_io
from insproc.io import rawcsv
from insproc.io.columnmap import GNSS_FIELDS, IMU_FIELDS, MAG_FIELDS, ColumnMap

OK = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large,
      HealthCheck.filter_too_much]


CASES: list[int] = []     # max_examples of every fuzz test of this module


def fuzz(n: int):
    CASES.append(n)
    return settings(max_examples=n, deadline=None, derandomize=True, database=None,
                    suppress_health_check=OK)


def outcome(func, *args, **kwargs):
    """The result, or the InsprocError (checked to be one line); anything else propagates."""
    try:
        return func(*args, **kwargs)
    except InsprocError as exc:
        text = str(exc)
        assert text and "\n" not in text and "\r" not in text, repr(text)
        return exc


# ------------------------------------------------------------------------------------------
# CSV documents

IMU_HEADER = ["time", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]
INC_HEADER = ["time", "dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z", "temp"]
GNSS_HEADER = ["time", "lat", "lon", "height", "sigma_n", "sigma_e", "sigma_d", "vel_n", "vel_e",
               "vel_d", "num_sats", "fix"]
MAG_HEADER = ["time", "mag_x", "mag_y", "mag_z"]
TRAJ_HEADER = ["time", "lat", "lon", "height", "vel_n", "vel_e", "vel_d", "roll", "pitch", "yaw",
               "status"]
HEADERS = [IMU_HEADER, INC_HEADER, GNSS_HEADER, MAG_HEADER, TRAJ_HEADER]

ODD_CELLS = ["", " ", "nan", "NaN", "-nan", "inf", "-Infinity", "1e400", "-1e999", "1e-400",
             "1e308", "-1.7976931348623157e308", "0x10", "1_000", "\u0661\u0662", "true", "null",
             "[1, 2]", '"1.5"', '"a,b"', '"', "  3.0  ", "+.5", "-", ".", "e5", "1e", "\x00",
             "\ufeff1", "1,5", "1;5", "#1", "%", "9" * 400, "0." + "0" * 400 + "1"]
cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=-1e3, max_value=1e3).map(lambda x: f"{x:.3f}"),
    st.integers(-(10 ** 30), 10 ** 30).map(str),
    st.sampled_from(ODD_CELLS),
    st.text(alphabet=string.printable + "\u00e9\u2013\ufeff", max_size=6),
)


@st.composite
def csv_document(draw, header: list[str] | None = None):
    """Bytes of a CSV file: header (maybe damaged), rows of odd cells, mixed delimiters and
    line endings, maybe a BOM, maybe truncated, maybe gzip."""
    header = list(draw(st.sampled_from(HEADERS)) if header is None else header)
    change = draw(st.integers(0, 5))
    if change == 1 and len(header) > 1:
        del header[draw(st.integers(0, len(header) - 1))]            # a missing column
    elif change == 2:
        header.append(draw(st.sampled_from(header)))                  # a duplicated column
    elif change == 3:
        header = draw(st.permutations(header))
    elif change == 4:
        header.insert(draw(st.integers(0, len(header))), "")          # an empty column name
    delimiter = draw(st.sampled_from([",", ",", ",", ";", "\t", " ", "|"]))
    mixed = draw(st.integers(0, 4)) == 0
    eol = draw(st.sampled_from(["\n", "\n", "\r\n", "\r"]))
    lines = [] if draw(st.integers(0, 9)) == 0 else [delimiter.join(header)]
    n_rows = draw(st.integers(0, 25))
    for k in range(n_rows):
        width = len(header) + (draw(st.integers(-2, 2)) if draw(st.integers(0, 6)) == 0 else 0)
        if draw(st.integers(0, 2)) == 0:
            row = [draw(cells) for _ in range(max(width, 0))]
        else:                                                           # mostly sane rows
            row = [repr(0.01 * k)] + [f"{draw(st.floats(-10, 10)):.6g}" for _ in range(width - 1)]
        d = draw(st.sampled_from([",", ";", "\t", " "])) if mixed else delimiter
        lines.append(d.join(row))
        if draw(st.integers(0, 15)) == 0:
            lines.append(draw(st.sampled_from(["", "   ", "# comment", "% comment"])))
    data = eol.join(lines) + (eol if draw(st.booleans()) else "")
    raw = data.encode("utf-8", "surrogatepass")
    if draw(st.integers(0, 5)) == 0:
        raw = b"\xef\xbb\xbf" + raw
    if draw(st.integers(0, 5)) == 0 and raw:
        raw = raw[: draw(st.integers(0, len(raw)))]                    # truncated
    if draw(st.integers(0, 7)) == 0:
        pos = draw(st.integers(0, len(raw)))
        raw = raw[:pos] + draw(st.binary(min_size=1, max_size=12)) + raw[pos:]  # garbage bytes
    if draw(st.integers(0, 9)) == 0:
        raw = gzip.compress(raw)
        if draw(st.booleans()):
            raw = raw[: draw(st.integers(0, len(raw)))]
    return raw


READERS = {
    "imu": csv_io.read_imu, "gnss": csv_io.read_gnss, "mag": csv_io.read_mag,
    "trajectory": csv_io.read_trajectory,
    "imu_raw": rawcsv.read_imu_raw, "gnss_raw": rawcsv.read_gnss_raw, "mag_raw": rawcsv.read_mag_raw,
}


@fuzz(700)
@given(blob=csv_document(), reader=st.sampled_from(sorted(READERS)))
def test_csv_readers_never_crash(tmp_path, blob, reader):
    path = tmp_path / "fuzz.csv"
    path.write_bytes(blob)
    result = outcome(READERS[reader], path)
    if not isinstance(result, InsprocError) and reader.endswith("_raw"):
        _check(result, reader)


def _check(raw, reader):
    """The input checks on whatever the tolerant reader returned."""
    from insproc.integrity import check_inputs
    from insproc.sensors.grades import load_grade

    kind = reader.split("_")[0]
    kwargs = {kind: raw, "extra_events": raw.events}
    if kind == "imu":
        kwargs["imu_spec"] = load_grade("consumer")
    if kind == "mag":
        kwargs["position"] = (0.7, 0.1, 100.0)
    report = outcome(check_inputs, **kwargs)
    if not isinstance(report, InsprocError):
        import json

        json.dumps(report.to_dict(), allow_nan=False)


# ------------------------------------------------------------------------------------------
# the input checks on arbitrary arrays

any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                      st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e300, 1.7976931348623157e308]))


@st.composite
def arrays(draw):
    import numpy as np

    n = draw(st.integers(0, 40))
    if draw(st.booleans()):
        t = np.array(draw(st.lists(any_float, min_size=n, max_size=n)), dtype=float)
    else:                                              # mostly regular, a few odd stamps
        t = np.arange(n) * draw(st.sampled_from([0.005, 1.0, 5e-324, 1e300]))
        for _ in range(draw(st.integers(0, 3))):
            if n:
                t[draw(st.integers(0, n - 1))] = draw(any_float)
    cols = np.array(draw(st.lists(st.lists(any_float, min_size=9, max_size=9), min_size=n,
                                  max_size=n)), dtype=float).reshape(n, 9)
    if draw(st.booleans()) and n:
        cols[:, :3] = draw(any_float)                 # constant (stuck or zero) channels
    return t, cols


@fuzz(250)
@given(data=arrays(), kind=st.sampled_from(["rate", "increment"]),
       soft=st.sampled_from([None, [[0.1, 0, 0], [0, 0, 0], [0, 0, 0]], [[-1, 0, 0], [0, 0, 0], [0, 0, 0]]]))
def test_input_checks_never_crash_on_any_numbers(data, kind, soft):
    import json
    from types import SimpleNamespace

    import numpy as np

    from insproc.integrity import check_inputs
    from insproc.sensors.grades import load_grade

    t, c = data
    imu = SimpleNamespace(time=t, gyro=c[:, :3], accel=c[:, 3:6], kind=kind)
    gnss = SimpleNamespace(time=t, L_a=c[:, 0], lambda_a=c[:, 1], h_a=c[:, 2], v_ea_n=c[:, 3:6],
                           sigma_r_n=c[:, 6:9], sigma_v_n=None, num_sats=c[:, 7], fix=c[:, 8])
    mag = SimpleNamespace(time=t, m_b=c[:, 6:9])
    report = outcome(check_inputs, imu, gnss, mag, imu_spec=load_grade("tactical"),
                     mag_soft_iron=None if soft is None else np.array(soft, dtype=float))
    if not isinstance(report, InsprocError):
        json.dumps(report.to_dict(), allow_nan=False)


# ------------------------------------------------------------------------------------------
# column maps (as a config gives them) with foreign files

UNITS = ["s", "ms", "us", "ns", "min", "h", "deg/s", "rad/s", "mrad/s", "g", "mg", "m/s^2",
         "ft/s^2", "deg", "rad", "uT", "nT", "gauss", "T", "m", "km", "ft", "degC", "K",
         "m/s", "kn", "1", "furlong", "", "deg/s/s", "((m))", "m^9", "m^(1/2)", "sqrt(Hz)",
         5, None, ["g"]]
map_values = st.one_of(
    st.integers(-3, 12), st.sampled_from(["time", "a", "", " x ", "gyro_x"]),
    st.none(), st.booleans(), st.floats(allow_nan=True), st.lists(st.integers(0, 3), max_size=3))


@st.composite
def column_map(draw, fields):
    d = {}
    if draw(st.booleans()):
        d["header"] = draw(st.sampled_from([True, False, True, "no", 0, None]))
    if draw(st.booleans()):
        names = draw(st.lists(st.sampled_from(list(fields) + ["bogus"]), max_size=8, unique=True))
        d["columns"] = {n: (i if draw(st.integers(0, 4)) else draw(map_values))
                        for i, n in enumerate(names)}
    if draw(st.booleans()):
        groups = ["time", "gyro", "accel", "dtheta", "dvel", "mag", "position", "height",
                  "velocity", "sigma", "temp", "gyro_z", "lat", "bogus"]
        d["units"] = {g: draw(st.sampled_from(UNITS))
                      for g in draw(st.lists(st.sampled_from(groups), max_size=4, unique=True))}
    if draw(st.integers(0, 3)) == 0:
        d["delimiter"] = draw(st.sampled_from([",", ";", "|", "\t", "tab", "whitespace", " ",
                                               "::", 1, ["a"], None]))
    if draw(st.integers(0, 3)) == 0:
        d["comment"] = draw(st.sampled_from(["#", "%", "//", "", "1", " ", 5, "######", None]))
    for key in ("skip_rows", "skip_last_rows"):
        if draw(st.integers(0, 3)) == 0:
            d[key] = draw(st.sampled_from([0, 1, 2, 5, 1000, -1, 1.5, "1", 10 ** 12, None]))
    if draw(st.integers(0, 3)) == 0:
        d["time"] = draw(st.sampled_from([
            {"scale": 1e-3}, {"scale": 0}, {"scale": -1}, {"scale": "1e400"}, {"offset": "18 s"},
            {"offset": "1 furlong"}, {"offset": 1e308, "scale": 1e308}, {"scale": [1]},
            {"bogus": 1}, [1, 2], "1 s", {"offset": float("nan")}]))
    if draw(st.integers(0, 3)) == 0:
        d["axes"] = draw(st.sampled_from([
            "FRD", "FLU", "RFU", "FFF", "FLD", "xyz", "", 7, [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
            [[1, 0, 0], [0, 1, 0]], [[2, 0, 0], [0, 1, 0], [0, 0, 1]], {"euler_deg": [180, -6.79, 185.35]},
            {"euler_deg": [1, 2]}, {"euler_deg": ["a", 0, 0]}, {"matrix": [[0, 1, 0], [1, 0, 0], [0, 0, -1]]},
            {"bogus": 1}, {"euler_deg": [0, 0, 0], "matrix": []}]))
    if draw(st.integers(0, 4)) == 0:
        d["kind"] = draw(st.sampled_from(["rate", "increment", "rates", 1, None]))
    if draw(st.integers(0, 9)) == 0:
        d[draw(st.sampled_from(["colums", "unit", 5]))] = 1
    return d


MAPPED = {"imu": (csv_io.read_imu, rawcsv.read_imu_raw, IMU_FIELDS, IMU_HEADER),
          "gnss": (csv_io.read_gnss, rawcsv.read_gnss_raw, GNSS_FIELDS, GNSS_HEADER),
          "mag": (csv_io.read_mag, rawcsv.read_mag_raw, MAG_FIELDS, MAG_HEADER)}


@fuzz(400)
@given(data=st.data(), what=st.sampled_from(sorted(MAPPED)), raw=st.booleans())
def test_column_maps_and_foreign_files_never_crash(tmp_path, data, what, raw):
    reader, raw_reader, fields, header = MAPPED[what]
    mapping = data.draw(column_map(fields))
    blob = data.draw(csv_document(header))
    path = tmp_path / "fuzz.csv"
    path.write_bytes(blob)
    cm = outcome(ColumnMap.from_dict, mapping, f"{what}.format")
    if isinstance(cm, InsprocError):
        return
    result = outcome(raw_reader if raw else reader, path, cm)
    if raw and not isinstance(result, InsprocError):
        _check(result, f"{what}_raw")


# ------------------------------------------------------------------------------------------
# YAML configs

SECTION_KEYS = {
    "imu": ["file", "format", "grade", "errors", "coning_sculling"],
    "gnss": ["file", "format", "lever_arm", "sigma", "velocity_sigma", "sigma_scale", "outages"],
    "mag": ["file", "hard_iron", "soft_iron", "declination", "intensity_tolerance"],
    "init": ["position", "velocity", "attitude", "sigma_position"],
    "time": ["start", "end", "date"],
    "nav": ["mechanization", "vertical_channel"],
    "filter": ["interval", "gate", "noise_scale"],
    "zupt": ["enabled", "gyro_threshold", "accel_threshold"],
    "output": ["rate"],
    "platform": [],
    "bogus": ["x"],
}
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10 ** 20), 10 ** 20), st.integers(10 ** 300, 10 ** 400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["tactical", "consumer", "car", "ned", "eci", "10 deg/h", "1, 2, 3 m",
                     "[1, 2, 3] cm", "45, 7, 250", "2025-07-08", "1 furlong", "-5 s", "1e400 m",
                     "", "~", "imu.csv", "../x.csv", "-", "\u00e9", "1 " + "(" * 80 + "m" + ")" * 80,
                     "[[1,0,0],[0,1,0],[0,0,1]] ppm", "1000 ug/sqrt(Hz)", "nan deg"]),
    st.text(max_size=10),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=12)


@st.composite
def config_dict(draw):
    d = {}
    for section in draw(st.lists(st.sampled_from(sorted(SECTION_KEYS)), max_size=5, unique=True)):
        if section == "platform":
            d["platform"] = draw(st.one_of(st.sampled_from(["car", "ship", "nope", "../car"]), values))
            continue
        keys = draw(st.lists(st.sampled_from(SECTION_KEYS[section] + ["bogus_key"]), max_size=4,
                             unique=True))
        d[section] = {k: draw(values) for k in keys}
        if section == "imu" and "format" in keys and draw(st.booleans()):
            d[section]["format"] = draw(column_map(IMU_FIELDS))
        if section == "imu" and "errors" in keys and draw(st.booleans()):
            d[section]["errors"] = draw(st.fixed_dictionaries({}, optional={
                "grade": st.sampled_from(["tactical", "nope", "Tactical", "../x", 1]),
                "accelerometer": st.dictionaries(
                    st.sampled_from(["noise", "bias_sd", "range", "quantization", "bogus", "M"]),
                    scalars, max_size=3),
                "gyroscope": st.dictionaries(
                    st.sampled_from(["noise", "bias", "g_sensitivity", "range", "scale_factor"]),
                    scalars, max_size=3)}))
    if draw(st.integers(0, 9)) == 0:
        return draw(values)                                   # not even a mapping
    return d


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data):
        return True


TAGS = ["!!python/object:os.system", "!!python/name:os.system", "!foo", "!!binary", "!!timestamp",
        "!!set", "!!omap", "!!str", "!!int", "!!float", "!<tag:example.com,2000:x>", "!"]


@st.composite
def yaml_text(draw):
    """A config as bytes: a dumped structure, then text damage of one kind or another."""
    try:
        text = yaml.dump(draw(config_dict()), Dumper=_NoAliases, allow_unicode=True,
                         default_flow_style=draw(st.sampled_from([None, True, False])))
    except yaml.YAMLError:
        text = "imu: {}\n"
    damage = draw(st.integers(0, 9))
    if damage == 1:
        pos = draw(st.integers(0, len(text)))
        text = text[:pos] + " " + draw(st.sampled_from(TAGS)) + " " + text[pos:]
    elif damage == 2:
        text = "a: &x [1, 2]\nb: *x\n" + text
    elif damage == 3:
        depth = draw(st.integers(10, 3000))
        text += "deep: " + "[" * depth + "]" * depth + "\n"
    elif damage == 4:
        depth = draw(st.integers(10, 200))
        text += "".join("  " * i + f"k{i}:\n" for i in range(depth)) + "  " * depth + "v: 1\n"
    elif damage == 5:
        text = text.replace("\n", "\r\n")
    elif damage == 6:
        text = text.replace("  ", "\t")
    elif damage == 7:
        text += draw(st.sampled_from(["key: value: other\n", "- a\nb: c\n", "{unclosed: [\n",
                                      "x: '\n", "? [complex]\n: key\n", "<<: {a: 1}\n"]))
    raw = text.encode("utf-8", "surrogatepass")
    if draw(st.integers(0, 5)) == 0:
        raw = b"\xef\xbb\xbf" + raw
    if damage == 8 and raw:
        raw = raw[: draw(st.integers(0, len(raw)))]
    if damage == 9:
        pos = draw(st.integers(0, len(raw)))
        raw = raw[:pos] + draw(st.binary(min_size=1, max_size=8)) + raw[pos:]
    return raw


def _load_config(path):
    from insproc.cli.commands.check import _imu_spec
    from insproc.cli.common import load_run_config

    cfg = load_run_config(str(path), {}, {})
    _imu_spec(cfg)
    return cfg


@fuzz(500)
@given(blob=yaml_text())
def test_yaml_configs_never_crash(tmp_path, blob):
    path = tmp_path / "config.yaml"
    path.write_bytes(blob)
    outcome(_load_config, path)


# ------------------------------------------------------------------------------------------
# the command line, end to end

def _assert_cli_ok(result):
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    assert result.exit_code in (0, 1, 2), result.output
    if result.exit_code == 2:
        text = result.stderr.strip()
        assert text.startswith("insproc: error: ") and "\n" not in text, text
    assert "Traceback" not in result.output


@fuzz(250)
@given(data=st.data())
def test_insproc_check_never_crashes(tmp_path, data, cli_runner):
    imu = tmp_path / "imu.csv"
    imu.write_bytes(data.draw(csv_document(data.draw(st.sampled_from([IMU_HEADER, INC_HEADER])))))
    args = ["check", "--imu", str(imu)]
    if data.draw(st.booleans()):
        gnss = tmp_path / "gnss.csv"
        gnss.write_bytes(data.draw(csv_document(GNSS_HEADER)))
        args += ["--gnss", str(gnss)]
    if data.draw(st.integers(0, 2)) == 0:
        config = tmp_path / "config.yaml"
        config.write_bytes(data.draw(yaml_text()))
        args.insert(1, str(config))
    for option, value in data.draw(st.lists(st.tuples(
            st.sampled_from(["--imu-grade", "--start", "--end", "--lever-arm", "--init-pos",
                             "--platform"]),
            st.sampled_from(["tactical", "nope", "1", "-1e400", "nan", "1,2", "45,7,250", "car",
                             "1 " + "(" * 400 + "s" + ")" * 400, ""])), max_size=2)):
        args += [option, value]
    if data.draw(st.booleans()):
        args.append("--json")
    result = cli_runner.invoke(cli, args)
    _assert_cli_ok(result)
    if "--json" in args and result.exit_code in (0, 1):
        import json

        assert json.loads(result.stdout)["exit_status"] == result.exit_code


@fuzz(100)
@given(blob=yaml_text())
def test_insproc_config_validate_never_crashes(tmp_path, blob, cli_runner):
    path = tmp_path / "config.yaml"
    path.write_bytes(blob)
    _assert_cli_ok(cli_runner.invoke(cli, ["config", "validate", str(path)]))


@fuzz(100)
@given(blob=csv_document(IMU_HEADER))
def test_insproc_run_never_crashes(tmp_path, blob, cli_runner):
    imu = tmp_path / "imu.csv"
    imu.write_bytes(blob)
    result = cli_runner.invoke(cli, ["run", "--imu", str(imu), "-o", str(tmp_path / "out"),
                                     "--init-pos", "45,7,250", "--init-att", "0,0,0",
                                     "--overwrite", "--quiet", "--no-plots"])
    _assert_cli_ok(result)


def test_case_count_meets_the_target():
    """The suite generates at least 2,000 malformed inputs."""
    assert len(CASES) == 7 and sum(CASES) >= 2000, CASES


@pytest.mark.parametrize("text", [
    "deep: " + "[" * 5000 + "]" * 5000 + "\n",
    "a: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n",
    "gnss:\n  lever_arm: [1" + "0" * 400 + ", 0, 0]\n",
    "gnss:\n  sigma_scale: 1" + "0" * 400 + "\n",
    "gnss:\n  lever_arm: '1 " + "(" * 500 + "m" + ")" * 500 + "'\n",
    "imu:\n  file: x.csv\n  format: {delimiter: [a]}\n",
])
def test_config_crashes_found_by_fuzzing_are_one_line_errors(tmp_path, text):
    path = tmp_path / "config.yaml"
    path.write_text(text)
    assert isinstance(outcome(_load_config, path), InsprocError)


@pytest.mark.parametrize("mapping", [
    {"units": {"gyro": "(" * 500 + "deg/s" + ")" * 500}},
    {"time": {"offset": 10 ** 400}},
    {"axes": {"euler_deg": [10 ** 400, 0, 0]}},
    {"delimiter": ["a"]},
])
def test_column_map_crashes_found_by_fuzzing_are_one_line_errors(mapping):
    assert isinstance(outcome(ColumnMap.from_dict, mapping, "imu.format"), InsprocError)
