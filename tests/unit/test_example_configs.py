"""The example configs of the real drive: the whole-log config (configs/examples/drive-0708.yaml,
run by benchmarks/real_drive.py) and the shipped sample's (drive-0708-sample.yaml, `make run`)
carry the same settings; only the files differ (and the whole log's incomplete last line)."""

from __future__ import annotations

from pathlib import Path

import yaml

EXAMPLES = Path(__file__).resolve().parents[2] / "configs" / "examples"


def _load(name):
    return yaml.safe_load((EXAMPLES / name).read_text())


def test_whole_drive_and_sample_configs_agree_but_for_the_files():
    whole, sample = _load("drive-0708.yaml"), _load("drive-0708-sample.yaml")
    assert whole["imu"]["file"].endswith("shared/data/drive-0708/imu_1934.csv")
    assert whole["gnss"]["file"].endswith("shared/data/drive-0708/gnss_1934_sf.pos")
    assert whole["imu"]["format"].pop("skip_last_rows") == 1
    for cfg in (whole, sample):
        del cfg["imu"]["file"], cfg["gnss"]["file"]
    assert whole == sample
