"""Steps shared by the commands that process logs: config loading, input reading, run.json."""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from insproc import __version__
from insproc.errors import ConfigError
from insproc.pipeline.config import RunConfig, merge_overrides, resolve_config


def load_run_config(config_path: str | None, overrides: dict, origin: dict[str, str]) -> RunConfig:
    """Config file + command-line overrides -> validated RunConfig.

    A ConfigError is re-addressed to where the bad value came from: the command-line option
    that set it, or the config file and the line of the key.

    The ``ahrs:`` section (the options of ``insproc ahrs``) is validated too and kept in
    ``raw``, so that one config file serves ``run``, ``ahrs`` and ``config validate``.
    """
    from insproc.pipeline.ahrs import resolve_ahrs_options

    data, lines, base_dir = read_config_file(config_path)
    ahrs_section = data.pop("ahrs", None)
    if ahrs_section is not None:
        try:
            resolve_ahrs_options(ahrs_section)
        except ConfigError as exc:
            raise readdress(exc, str(config_path), lines) from None
    cfg = resolve_run_config(data, lines, base_dir, config_path, overrides, origin)
    if ahrs_section is not None:
        cfg.raw["ahrs"] = ahrs_section
    return cfg


def read_config_file(config_path: str | None) -> tuple[dict, dict[str, int], Path]:
    """A config file's data, the line of every key, and the folder its paths are relative to
    (no file: empty, and the working directory)."""
    from insproc.io.configfile import load_config_file

    if config_path is None:
        return {}, {}, Path.cwd()
    data, lines = load_config_file(config_path)
    return data, lines, Path(config_path).resolve().parent


def resolve_run_config(data: dict, lines: dict[str, int], base_dir: Path, config_path: str | None,
                       overrides: dict, origin: dict[str, str]) -> RunConfig:
    """A config file's sections (read by the caller: ``lines`` its key lines) + command-line
    overrides + the platform preset -> validated RunConfig, errors re-addressed as in
    :func:`load_run_config`."""
    from insproc.io.columnmap import ColumnMap

    merged = merge_overrides(data, overrides)
    platform = merged.pop("platform", None)
    if platform is not None:
        preset = load_platform(platform, "--platform" if "platform" in origin else
                               (str(config_path) if config_path else "platform"))
        merged = _merge_under(preset, merged)
    try:
        cfg = resolve_config(merged, base_dir=base_dir, parse_format=ColumnMap.from_dict)
    except ConfigError as exc:
        key = exc.source or ""
        top = next((k for k in origin if key == k or key.startswith((k + ".", k + "["))), None)
        if top is not None:
            raise ConfigError(f"{exc.message}", source=origin[top], hint=exc.hint) from None
        if config_path is not None:
            raise readdress(exc, str(config_path), lines) from None
        raise
    if platform is not None:
        cfg.raw["platform"] = platform
    return cfg


def readdress_key(exc: ConfigError, config_path: str | None, origin: dict[str, str]) -> ConfigError:
    """A ConfigError raised later in a run about a config key (``exc.source`` the key path)
    re-addressed as :func:`load_run_config` does: to the command-line option that set the
    key, else to the config file and the key's line; other errors unchanged."""
    from insproc.io.configfile import load_config_file
    from insproc.pipeline.config import OPTIONS

    key = exc.source or ""
    if exc.line is not None or not any(key == o.key or key.startswith(o.key + ".")
                                       for o in OPTIONS):
        return exc
    top = next((k for k in origin if key == k or key.startswith((k + ".", k + "["))), None)
    if top is not None:
        return ConfigError(exc.message, source=origin[top], hint=exc.hint)
    if config_path is not None:
        _, lines = load_config_file(config_path)
        return readdress(exc, str(config_path), lines)
    return exc


def readdress(exc: ConfigError, path: str, lines: dict[str, int]) -> ConfigError:
    """A key-path ConfigError re-addressed to the config file and the line of the key."""
    from insproc.io.configfile import line_of

    key = exc.source or ""
    message = exc.message if (not key or key in exc.message) else f"{key}: {exc.message}"
    return ConfigError(message, source=path, line=line_of(key, lines) if key else None, hint=exc.hint)


PLATFORMS_DIR = Path(__file__).resolve().parents[2] / "configs" / "platforms"


def platform_names() -> list[str]:
    return sorted(p.stem for p in PLATFORMS_DIR.glob("*.yaml"))


def load_platform(name: object, where: str) -> dict:
    """The config sections of a platform preset (configs/platforms/NAME.yaml)."""
    import re

    from insproc.io.configfile import load_config_file

    names = platform_names()
    if not isinstance(name, str) or not re.fullmatch(r"[a-z0-9_-]{1,64}", name) or name not in names:
        raise ConfigError(f"unknown platform {name!r}", source=where,
                          hint="platforms are " + ", ".join(names))
    data, _ = load_config_file(PLATFORMS_DIR / f"{name}.yaml")
    return data


def _merge_under(base: dict, top: dict) -> dict:
    """``top`` over ``base``, section by section (top wins)."""
    from insproc.io.configfile import merge_sections

    return merge_sections(base, top)


def require_imu(config: RunConfig) -> None:
    if config.imu.file is None:
        raise ConfigError("no IMU log given", source="imu.file",
                          hint="set imu.file in the config or pass --imu PATH")


def sha256_of(path: Path | None) -> str | None:
    """Checksum of an input file (None for stdin or no file)."""
    if path is None or str(path) == "-":
        return None
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"insproc": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "numba", "polars", "click", "pyyaml"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:  # pragma: no cover
            out[pkg] = "not installed"
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return value.item()
    return value


def run_record(config_path: str | None, config: RunConfig, inputs: dict[str, dict], info: dict,
               stats: dict, findings: list[dict] | None = None) -> str:
    """The run.json text: effective config, versions, input checksums, counts, timings; with
    ``findings`` (dicts with a ``severity``), those and the ``verdict``: ``suspect`` when one
    has severity error, else ``ok``.

    Mountings taken from a log's transforms (io.mcap_input.mcap_readers) go to ``info``, so
    that ``config`` stays a config the run can be repeated with."""
    raw = dict(config.raw)
    mounting = raw.pop("mounting", None)
    if mounting is not None:
        info = {**info, "mounting": mounting}
    record = {
        "insproc_version": __version__,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": sys.argv,
        "config_file": None if config_path is None else str(Path(config_path).resolve()),
        "config": raw,
        "inputs": inputs,
        "versions": versions(),
        "info": info,
        "stats": stats,
    }
    if findings is not None:
        record["verdict"] = "suspect" if any(f.get("severity") == "error" for f in findings) \
            else "ok"
        record["findings"] = findings
    return json.dumps(_jsonable(record), indent=2, allow_nan=False, default=str) + "\n"


def json_text(record) -> str:
    """A JSON document of a record (NaN and infinities as null)."""
    return json.dumps(_jsonable(record), indent=2, allow_nan=False, default=str) + "\n"


def scenario_error_loader(errors: dict):
    """A scenario's ``imu: {grade, errors}`` -> ImuErrorSpec (the grade preset, overridden)."""
    from insproc.sensors.grades import spec_from_dict

    spec = dict(errors.get("overrides") or {})
    if errors.get("grade"):
        spec["grade"] = errors["grade"]
    try:
        return spec_from_dict(spec, key="imu.errors")
    except ConfigError as exc:
        if exc.source == "imu.errors.grade":  # the grade is written as imu.grade
            raise ConfigError(exc.message, source="imu.grade", hint=exc.hint) from None
        raise


def finding_line(finding) -> str:
    """The stderr line of one finding: ``insproc: warning: <where>: <detail>``.

    ``<where>`` is the finding's ``source`` (a file name, with ``:line`` when the finding has
    one) where it has such an attribute, else its ``sensor`` (``odometry``, ``imu``, ...)."""
    source = getattr(finding, "source", None)
    if source:
        line = getattr(finding, "line", None)
        where = f"{source}:{line}" if line is not None else str(source)
    else:
        where = str(finding.sensor)
    detail = " ".join(str(finding.detail).split())
    return f"insproc: warning: {where}: {detail}"


def finish_with_findings(ctx, findings) -> int:
    """The end of a command that finished and wrote everything: one stderr line per finding
    (also with --quiet; :func:`finding_line`), then the exit status.

    Parameters
    ----------
    ctx : click.Context or None
        The command's context; with one, a finding of severity ``error`` ends the command with
        exit status 1 (``ctx.exit(1)``).  With None the status is only returned.
    findings : iterable
        :class:`insproc.integrity.events.IntegrityEvent` or objects with ``.sensor``,
        ``.type``, ``.severity`` and ``.detail`` (optionally ``.source`` and ``.line``).

    Returns
    -------
    int
        0 when no finding has severity ``error`` (the command's exit status), else 1 (only
        returned when ``ctx`` is None).
    """
    import click

    findings = list(findings)
    for finding in findings:
        click.echo(finding_line(finding), err=True)
    code = 1 if any(getattr(f, "severity", None) == "error" for f in findings) else 0
    if code and ctx is not None:
        ctx.exit(code)
    return code


def validate_before_data(cfg) -> None:
    """:func:`insproc.pipeline.config.check_before_data` of a run config, the IMU file sniffed
    for a message log (MCAP, ROS bag): what ``config validate``, ``check`` and ``run`` refuse
    before any log is read."""
    from insproc.io.mcap_input import is_mcap
    from insproc.pipeline.config import check_before_data

    check_before_data(cfg, message_log=cfg.imu.file is not None and is_mcap(cfg.imu.file))
