"""One config file for run, ahrs and `config validate`: the ahrs: section is validated by all."""

from __future__ import annotations

from click.testing import CliRunner

from insproc.cli.main import cli


def _validate(tmp_path, text: str):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    (tmp_path / "x.csv").write_text("")        # validate checks that the inputs exist
    return CliRunner().invoke(cli, ["config", "validate", str(path)]), path


def test_ahrs_section_is_valid_in_a_run_config(tmp_path):
    res, path = _validate(tmp_path, "imu: {file: x.csv}\nahrs: {bias_window: 10 s, method: kf}\n")
    assert res.exit_code == 0, res.output
    assert f"{path}: ok" in res.output


def test_bad_ahrs_key_is_named_with_its_line(tmp_path):
    res, path = _validate(tmp_path, "imu: {file: x.csv}\n\nahrs:\n  bias_windw: 10 s\n")
    assert res.exit_code == 2
    assert f"{path}:4" in res.output and "ahrs.bias_window" in res.output
    assert "Traceback" not in res.output
