"""Writing MCAP: lossless canonical tables, Foxglove schemas, independent readers."""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from insproc.errors import DataError
from insproc.io.mcap_input import read_mcap
from insproc.io.mcap_output import read_tables, table_kind, write_tables



def _tables(rng, n=200):
    t = 1_432_235_497.988949 + np.cumsum(rng.uniform(0.01, 0.04, n))
    imu = {"time": t, **{f"gyro_{a}": rng.normal(0, 0.1, n) for a in "xyz"},
           **{f"accel_{a}": rng.normal(0, 1, n) for a in "xyz"}}
    imu["accel_z"] -= 9.80665
    tg = t[::10]
    m = tg.size
    gnss = {"time": tg, "lat": 42.3758 + rng.normal(0, 1e-4, m),
            "lon": -71.1474 + rng.normal(0, 1e-4, m), "height": rng.normal(10, 3, m),
            "sigma_n": np.full(m, 0.9), "sigma_e": np.full(m, 0.9), "sigma_d": np.full(m, 1.8),
            "num_sats": rng.integers(4, 20, m).astype(float), "fix": np.full(m, 2.0)}
    gnss["sigma_n"][3] = np.nan
    traj = {"time": t, "lat": 42.3758 + rng.normal(0, 1e-4, n), "lon": -71.1474 + rng.normal(0, 1e-4, n),
            "height": rng.normal(10, 3, n), "vel_n": rng.normal(0, 1, n), "vel_e": rng.normal(0, 1, n),
            "vel_d": rng.normal(0, 0.1, n), "roll": rng.uniform(-5, 5, n), "pitch": rng.uniform(-5, 5, n),
            "yaw": rng.uniform(-180, 180, n), "sigma_n": rng.uniform(0.1, 1, n),
            "sigma_e": rng.uniform(0.1, 1, n), "sigma_d": rng.uniform(0.1, 1, n),
            "accel_bias_x": rng.normal(0, 0.01, n)}
    mag = {"time": t, **{f"mag_{a}": rng.normal(0, 30, n) for a in "xyz"}}
    return [("imu", imu), ("gnss", gnss), ("mag", mag), ("trajectory", traj)]


def test_tables_round_trip_bit_for_bit(tmp_path, rng):
    tables = _tables(rng)
    write_tables(tmp_path / "x.mcap", tables)
    back = read_tables(tmp_path / "x.mcap")
    assert [k for k, _ in back] == [k for k, _ in tables]
    for (_, a), (_, b) in zip(tables, back):
        assert list(a) == list(b)
        for name in a:
            np.testing.assert_array_equal(b[name], a[name], err_msg=name)  # NaN == NaN here


def test_insproc_mcap_is_a_run_input(tmp_path, rng):
    tables = _tables(rng)
    write_tables(tmp_path / "x.mcap", tables)
    log = read_mcap(tmp_path / "x.mcap")
    imu = dict(tables)["imu"]
    np.testing.assert_array_equal(log.imu.time, imu["time"])
    np.testing.assert_array_equal(log.imu.gyro[:, 2], imu["gyro_z"])        # already FRD
    np.testing.assert_allclose(log.mag.m_b[:, 0], dict(tables)["mag"]["mag_x"] * 1e-6)
    assert np.isnan(log.gnss.sigma_r_n[3, 0]) and len(log.gnss) == 20


def test_schemas_seen_by_the_mcap_library(tmp_path, rng):
    """mcap's own reader: schema names and encodings, json payloads, the Foxglove fields."""
    from mcap.reader import make_reader

    write_tables(tmp_path / "x.mcap", _tables(rng))
    with open(tmp_path / "x.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                            c.message_encoding) for c in summary.channels.values()}
        msgs: dict[str, list] = {}
        for _schema, channel, message in reader.iter_messages():
            msgs.setdefault(channel.topic, []).append(json.loads(message.data))
    assert topics["/gnss/fix"] == ("foxglove.LocationFix", "jsonschema", "json")
    assert topics["/trajectory/fix"][0] == "foxglove.LocationFix"
    assert topics["/trajectory/pose"][0] == "foxglove.PoseInFrame"
    assert topics["/tf"][0] == "foxglove.FrameTransform"
    assert topics["/insproc/trajectory"][0] == "insproc.TrajectoryState"
    fix = msgs["/trajectory/fix"][0]
    assert fix["position_covariance_type"] == 2 and len(fix["position_covariance"]) == 9
    tf = msgs["/tf"][0]
    assert tf["parent_frame_id"] == "enu" and tf["child_frame_id"] == "base_link"
    np.testing.assert_allclose([tf["translation"][a] for a in "xyz"], 0.0, atol=1e-9)
    q = np.array([tf["rotation"][a] for a in "xyzw"])
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert msgs["/gnss/fix"][3]["position_covariance_type"] == 0        # a NaN sigma
    assert schema_of(summary, "/insproc/imu")["properties"]["gyro_x"]["type"] == ["number", "null"]


def schema_of(summary, topic):
    c = next(c for c in summary.channels.values() if c.topic == topic)
    return json.loads(summary.schemas[c.schema_id].data)


def test_table_kind():
    assert table_kind(["time", "lat", "lon", "height"]) == "gnss"
    assert table_kind(["time", "lat", "lon", "height", "roll", "pitch", "yaw"]) == "trajectory"
    assert table_kind(["time", "dtheta_x"]) == "imu"
    with pytest.raises(DataError, match="not a canonical table"):
        table_kind(["t", "x"])


NODE_SCRIPT = """
const fs = require('fs');
const { McapStreamReader } = require('@mcap/core');
const zstd = require('@foxglove/wasm-zstd');
(async () => {
await zstd.isLoaded;
const reader = new McapStreamReader({decompressHandlers: {
  zstd: (data, size) => zstd.decompress(data, Number(size))}});
reader.append(new Uint8Array(fs.readFileSync(process.argv[2])));
const schemas = {}, channels = {}, counts = {};
let rec;
while ((rec = reader.nextRecord())) {
  if (rec.type === 'Schema') schemas[rec.id] = rec.name + '/' + rec.encoding;
  if (rec.type === 'Channel') channels[rec.id] = [rec.topic, schemas[rec.schemaId], rec.messageEncoding];
  if (rec.type === 'Message') {
    const t = channels[rec.channelId][0];
    JSON.parse(new TextDecoder().decode(rec.data));
    counts[t] = (counts[t] || 0) + 1;
  }
}
console.log(JSON.stringify({channels: Object.values(channels), counts}));
})();
"""


def test_read_back_by_the_typescript_reader(tmp_path, rng):
    """@mcap/core (npm) under node, with @foxglove/wasm-zstd for the zstd chunks; installed
    once into a folder of the system's temporary directory."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node is not installed")
    cache = Path(tempfile.gettempdir()) / "insproc-node-mcap"
    if not (cache / "node_modules" / "@foxglove" / "wasm-zstd").exists():
        cache.mkdir(parents=True, exist_ok=True)
        done = subprocess.run([npm, "install", "--no-save", "--prefix", str(cache), "@mcap/core",
                               "@foxglove/wasm-zstd"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
    write_tables(tmp_path / "x.mcap", _tables(rng))
    script = cache / "read.js"
    script.write_text(NODE_SCRIPT)
    run = subprocess.run([node, str(script), str(tmp_path / "x.mcap")], capture_output=True,
                         text=True, timeout=120, cwd=cache)
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout)
    channels = {c[0]: c[1:] for c in out["channels"]}
    assert channels["/trajectory/fix"] == ["foxglove.LocationFix/jsonschema", "json"]
    assert channels["/tf"] == ["foxglove.FrameTransform/jsonschema", "json"]
    assert channels["/trajectory/pose"] == ["foxglove.PoseInFrame/jsonschema", "json"]
    assert out["counts"]["/insproc/imu"] == 200 and out["counts"]["/gnss/fix"] == 20
