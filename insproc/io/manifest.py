"""The logs of a batch: sources (files, folders, globs, manifests) -> :class:`LogSpec` list,
the layered config of a log, and its fingerprint (SHA-256 of the inputs and the config).

Sources
-------
- an IMU CSV (``.csv``, ``.csv.gz``): one log, named after the file (``imu.csv`` after its
  folder);
- a YAML run config: one log whose config names its inputs (as for ``insproc run CONFIG``),
  named after the file;
- a folder holding ``imu.csv``: one log named after the folder, with the folder's
  ``gnss.csv`` and ``mag.csv`` as inputs and ``truth.csv`` as the reference (the layout
  ``insproc simulate`` writes);
- any other folder: each of its sub-folders that holds ``imu.csv`` and each YAML or CSV file
  in it, as above (one level);
- a glob (``logs/*/imu.csv``, ``fleet/**/*.yaml``): every match, as above;
- a manifest: a YAML file with a ``logs:`` list, or a CSV file whose header has an ``imu`` or
  ``config`` column.  One log per row, with its own config and config overrides.

A YAML manifest::

    config: fleet.yaml          # optional: under every row's own config
    logs:
      - name: car-01
        imu: car-01/imu.csv
        gnss: car-01/gnss.csv
        reference: car-01/truth.csv
        set: {gnss.lever_arm: [0.5, -0.3, -1.2], imu: {grade: tactical}}
      - name: car-02
        config: car-02.yaml
      - car-03/                 # any source, as on the command line

A CSV manifest: columns ``name``, ``config``, ``imu``, ``gnss``, ``mag``, ``reference`` and any
dotted config key (``imu.grade``, ``gnss.lever_arm``); empty cells are not set; each cell is
read as a YAML scalar (``true``, ``0.5``, ``[1, 2, 3]``; configs are data: safe loading only).
Paths in a manifest are relative to the manifest's folder.

Names are plain folder names inside OUTROOT: a manifest's ``name`` that is absolute, holds a
path separator or ``..``, starts with a dot or is reserved is refused; names derived from files
are made safe.  Two logs of one name are refused before any work.

The config of a log is layered, lowest first: ``--config``, a manifest's ``config``, the log's
own config file, the manifest's overrides, the input files found in the log's folder.  Each
file's relative input paths are relative to that file's folder.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import os
import re
import stat
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from insproc import __version__
from insproc.errors import ConfigError
from insproc.io.configfile import line_of, load_config_file
from insproc.io.limits import read_input
from insproc.pipeline.batch import LogSpec
from insproc.pipeline.config import OPTIONS, merge_overrides

__all__ = ["expand_sources", "read_manifest", "check_log_name", "derived_name", "config_data",
           "fingerprint", "sha256_file", "RESERVED_NAMES", "INPUT_KEYS"]

#: Names that an output folder may not take (the batch's own files in OUTROOT).
RESERVED_NAMES = frozenset({"summary.csv", "summary.json", "batch.json"})
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,127}")
#: The input file keys of a run config, by manifest column.
INPUT_KEYS = {"imu": "imu.file", "gnss": "gnss.file", "mag": "mag.file"}
_ROW_KEYS = ("name", "config", "imu", "gnss", "mag", "reference", "set")
_CONFIG_KEYS = frozenset(o.key for o in OPTIONS) | {"platform"}
_YAML_SUFFIXES = (".yaml", ".yml")
_CSV_SUFFIXES = (".csv", ".csv.gz")
_GLOB_CHARS = re.compile(r"[*?\[]")
#: Larger manifests are refused.
MAX_MANIFEST_BYTES = 16 << 20
#: Files a folder log may hold beside imu.csv: (config key or "reference", file names).
_FOLDER_FILES = (("imu.file", ("imu.csv", "imu.csv.gz")), ("gnss.file", ("gnss.csv", "gnss.csv.gz")),
                 ("mag.file", ("mag.csv", "mag.csv.gz")), ("reference", ("truth.csv", "truth.csv.gz")))


# ---------------------------------------------------------------------------------------------
# names

def check_log_name(name: Any, where: str, line: int | None = None) -> str:
    """A log name given by the user: a plain folder name inside OUTROOT, else ConfigError."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"log name {name!r} is not a text", source=where, line=line)
    if Path(name).is_absolute() or "/" in name or "\\" in name or ".." in name.split("/"):
        raise ConfigError(f"log name {name!r} must be a plain folder name, not a path",
                          source=where, line=line, hint="outputs never leave OUTROOT")
    if not _NAME.fullmatch(name) or name in RESERVED_NAMES:
        raise ConfigError(f"log name {name!r} is not allowed", source=where, line=line,
                          hint="use letters, digits, '.', '_', '+' and '-', not starting with a dot")
    return name


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".csv.gz", ".csv", ".yaml", ".yml", ".gz"):
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def derived_name(path: Path) -> str:
    """The log name of a file or folder: its stem (``imu.csv``: its folder's name), made safe."""
    stem = path.name if path.is_dir() else _stem(path)
    if stem.lower() == "imu" and not path.is_dir():
        stem = path.resolve().parent.name
    safe = re.sub(r"[^A-Za-z0-9._+-]", "_", stem).lstrip(".") or "log"
    if not safe[0].isalnum():
        safe = "log" + safe
    safe = safe[:128]
    return safe + "_" if safe in RESERVED_NAMES else safe


# ---------------------------------------------------------------------------------------------
# sources

def _folder_inputs(folder: Path) -> tuple[dict[str, str], str | None] | None:
    """The inputs of a folder log (None when the folder holds no imu.csv)."""
    found: dict[str, str] = {}
    reference = None
    for key, names in _FOLDER_FILES:
        path = next((folder / n for n in names if (folder / n).is_file()), None)
        if path is None:
            continue
        if key == "reference":
            reference = str(path.absolute())
        else:
            found[key] = str(path.absolute())
    if "imu.file" not in found:
        return None
    return found, reference


def _regular(path: Path) -> bool:
    """A regular file (never open a FIFO or a device to look at it: it may block forever)."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def _is_csv_manifest(path: Path) -> bool:
    """A CSV file whose header has an ``imu`` or ``config`` column."""
    if path.name.lower().endswith(".gz") or not _regular(path):
        return False
    try:
        with open(path, "r", encoding="utf-8-sig", errors="replace", newline="") as fh:
            for _ in range(64):
                line = fh.readline(65536)
                if not line:
                    return False
                if line.strip() and not line.lstrip().startswith("#"):
                    cols = {c.strip().lower() for c in next(csv.reader([line]), [])}
                    return bool(cols & {"imu", "config"})
    except OSError:
        return False
    return False


def _log_of_file(path: Path, base_configs: tuple[str, ...], origin: str) -> list[LogSpec]:
    """The logs of one file source: a manifest's rows, or one log."""
    lower = path.name.lower()
    if lower.endswith(_YAML_SUFFIXES):
        data, lines = load_config_file(path)
        if "logs" in data:
            return read_manifest(path, base_configs, data=data, lines=lines)
        return [LogSpec(name=derived_name(path), origin=origin,
                        configs=(*base_configs, str(path.absolute())))]
    if lower.endswith(_CSV_SUFFIXES):
        if _is_csv_manifest(path):
            return read_manifest(path, base_configs)
        spec_inputs = {"imu.file": str(path.absolute())}
        reference = None
        if lower in ("imu.csv", "imu.csv.gz"):  # the other files of its folder come along
            found = _folder_inputs(path.absolute().parent)
            if found is not None:
                spec_inputs, reference = found
        return [LogSpec(name=derived_name(path), origin=origin, configs=base_configs,
                        overrides=spec_inputs, reference=reference)]
    raise ConfigError("not a log, config or manifest (expected .csv, .csv.gz, .yaml or .yml, "
                      "or a folder)", source=origin)


def _expand_one(text: str, base_configs: tuple[str, ...], relative_to: Path | None,
                where: str, line: int | None, skip: Path | None) -> list[LogSpec]:
    raw = Path(text).expanduser()
    path = raw if raw.is_absolute() or relative_to is None else relative_to / raw
    if not path.exists() and _GLOB_CHARS.search(text):
        pattern = str(path)
        matches = sorted(glob.glob(pattern, recursive=True))
        if not matches:
            raise ConfigError(f"no file matches {text!r}", source=where, line=line)
        out: list[LogSpec] = []
        for m in matches:
            mp = Path(m)
            if mp.is_dir():
                out += _logs_of_folder(mp, base_configs, skip)
            else:
                out += _log_of_file(mp, base_configs, m)
        return out
    if not path.exists():
        raise ConfigError(f"{text!r} does not exist", source=where, line=line)
    if path.is_dir():
        return _logs_of_folder(path, base_configs, skip)
    return _log_of_file(path, base_configs, str(path))


def _logs_of_folder(folder: Path, base_configs: tuple[str, ...], skip: Path | None) -> list[LogSpec]:
    if skip is not None and folder.resolve() == skip:
        return []
    found = _folder_inputs(folder)
    if found is not None:
        inputs, reference = found
        return [LogSpec(name=derived_name(folder), origin=str(folder), configs=base_configs,
                        overrides=inputs, reference=reference)]
    out: list[LogSpec] = []
    for child in sorted(folder.iterdir()):
        if child.name.startswith("."):
            continue
        if child.is_dir():
            if (skip is None or child.resolve() != skip) and _folder_inputs(child) is not None:
                out += _logs_of_folder(child, base_configs, skip)
        elif child.name.lower().endswith(_YAML_SUFFIXES + _CSV_SUFFIXES):
            out += _log_of_file(child, base_configs, str(child))
    return out


def expand_sources(sources: Sequence[str], *, base_config: str | None = None,
                   outroot: str | Path | None = None) -> list[LogSpec]:
    """Every log of the command line's SOURCES, in order.

    Parameters
    ----------
    sources : sequence of str
        Files, folders, globs and manifests (see the module docstring).
    base_config : str, optional
        ``--config``: a run config under every log's own.
    outroot : path, optional
        The batch's output folder, never taken as a source.

    Raises
    ------
    ConfigError
        A source that does not exist or matches nothing, a bad manifest, an unsafe name, two
        logs of one name, no log at all.
    """
    base = () if base_config is None else (str(Path(base_config).expanduser().absolute()),)
    if base_config is not None:
        load_config_file(base[0])  # a missing or broken --config stops the batch before any work
    skip = None if outroot is None else Path(outroot).expanduser().resolve()
    specs: list[LogSpec] = []
    for text in sources:
        specs += _expand_one(text, base, None, text, None, skip)
    if not specs:
        raise ConfigError("no logs found in the sources", source=", ".join(sources) or None,
                          hint="give IMU CSV files, run configs, folders, globs or a manifest")
    seen: dict[str, str] = {}
    for s in specs:
        if s.name in seen:
            raise ConfigError(f"two logs are named {s.name!r} ({seen[s.name]} and {s.origin})",
                              hint="name them in a manifest (a 'name' per row)")
        seen[s.name] = s.origin
    return specs


# ---------------------------------------------------------------------------------------------
# manifests

def _absolute(value: Any, folder: Path, where: str, line: int | None) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"expected a file path, got {value!r}", source=where, line=line)
    if value.strip() == "-":
        raise ConfigError("standard input cannot be a batch input", source=where, line=line)
    p = Path(value).expanduser()
    return str(p if p.is_absolute() else (folder / p).absolute())


def _check_key(key: Any, where: str, line: int | None) -> str:
    if not isinstance(key, str) or key not in _CONFIG_KEYS:
        import difflib

        near = difflib.get_close_matches(str(key), sorted(_CONFIG_KEYS), n=1, cutoff=0.5)
        raise ConfigError(f"unknown config key {key!r}", source=where, line=line,
                          hint=f"did you mean {near[0]!r}?" if near else "see `insproc config show`")
    return key


def _dotted(overrides: Mapping[str, Any], where: str, line: int | None) -> dict[str, Any]:
    """``set:`` overrides (dotted keys or whole sections) -> dotted keys."""
    if not isinstance(overrides, Mapping):
        raise ConfigError("'set' must be a mapping of config keys", source=where, line=line)
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        if isinstance(key, str) and "." not in key and isinstance(value, Mapping):
            for sub, v in value.items():
                out[_check_key(f"{key}.{sub}", where, line)] = v
        else:
            out[_check_key(key, where, line)] = value
    return out


def _row_spec(row: Mapping[str, Any], folder: Path, base_configs: tuple[str, ...],
              where: str, line: int | None, extra: Mapping[str, Any] | None = None) -> LogSpec:
    """One manifest row -> LogSpec (paths absolute, keys checked)."""
    for key in row:
        if key not in _ROW_KEYS:
            import difflib

            near = difflib.get_close_matches(str(key), _ROW_KEYS, n=1, cutoff=0.5)
            raise ConfigError(f"unknown manifest key {key!r}", source=where, line=line,
                              hint=f"did you mean {near[0]!r}?" if near else
                              "row keys are " + ", ".join(_ROW_KEYS))
    config = row.get("config")
    configs = base_configs
    if config is not None:
        configs = (*base_configs, _absolute(config, folder, where, line))
    overrides: dict[str, Any] = {}
    if row.get("set") is not None:
        overrides.update(_dotted(row["set"], where, line))
    if extra:
        overrides.update(extra)
    for key in INPUT_KEYS.values():  # a file named by a config key, relative to the manifest
        if key in overrides:
            overrides[key] = _absolute(overrides[key], folder, where, line)
    for column, key in INPUT_KEYS.items():
        if row.get(column) is not None:
            overrides[key] = _absolute(row[column], folder, where, line)
    if config is None and "imu.file" not in overrides:
        raise ConfigError("a manifest row needs an 'imu' file or a 'config'", source=where, line=line)
    reference = None
    if row.get("reference") is not None:
        reference = _absolute(row["reference"], folder, where, line)
    if row.get("name") is not None:
        name = check_log_name(row["name"], where, line)
    else:
        name = derived_name(Path(configs[-1] if config is not None else overrides["imu.file"]))
    origin = f"{where}:{line}" if line else where
    return LogSpec(name=name, origin=origin, configs=configs, overrides=overrides,
                   overrides_origin=origin, reference=reference)


def read_manifest(path: str | Path, base_configs: tuple[str, ...] = (), *,
                  data: dict | None = None, lines: dict[str, int] | None = None) -> list[LogSpec]:
    """The logs of a YAML or CSV manifest (see the module docstring).

    Raises
    ------
    ConfigError
        With the manifest's name and the line of the offending row.
    """
    p = Path(path)
    where = str(path)
    folder = p.absolute().parent
    if p.name.lower().endswith(_YAML_SUFFIXES):
        if data is None:
            data, lines = load_config_file(p)
        lines = lines or {}
        for key in data:
            if key not in ("config", "logs"):
                raise ConfigError(f"unknown manifest key {key!r}", source=where,
                                  line=line_of(str(key), lines), hint="a manifest has 'config' and 'logs'")
        base = base_configs
        if data.get("config") is not None:
            base = (*base_configs, _absolute(data["config"], folder, where, line_of("config", lines)))
        rows = data.get("logs")
        if not isinstance(rows, list):
            raise ConfigError("'logs' must be a list of logs", source=where, line=line_of("logs", lines))
        out: list[LogSpec] = []
        for i, row in enumerate(rows):
            line = line_of(f"logs[{i}]", lines)
            if isinstance(row, str):
                out += _expand_one(row, base, folder, where, line, None)
            elif isinstance(row, dict):
                out.append(_row_spec(row, folder, base, where, line))
            else:
                raise ConfigError("a log is a mapping (name, imu, config, ...) or a source path",
                                  source=where, line=line)
        return out
    return _read_csv_manifest(p, base_configs)


def _cell(text: str, where: str, line: int) -> Any:
    """A CSV cell as a YAML scalar (safe loading), else the text."""
    if len(text) > 4096:
        raise ConfigError("a manifest cell is longer than 4096 characters", source=where, line=line)
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return text if isinstance(value, dict) else value


def _read_csv_manifest(path: Path, base_configs: tuple[str, ...]) -> list[LogSpec]:
    where = str(path)
    try:
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise ConfigError(f"manifest is larger than {MAX_MANIFEST_BYTES} bytes", source=where)
        text = read_input(path, MAX_MANIFEST_BYTES, "manifest", text=False)[1].decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ConfigError("not UTF-8 text", source=where) from None
    except OSError as exc:
        raise ConfigError(f"cannot read the manifest: {exc.strerror}", source=where) from None
    reader = csv.reader(io.StringIO(text, newline=""))
    header: list[str] | None = None
    folder = path.absolute().parent
    out: list[LogSpec] = []
    for cells in reader:
        line = reader.line_num
        if not any(c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in cells]
            for col in header:
                if col.lower() not in _ROW_KEYS[:-1] and col not in _CONFIG_KEYS:
                    _check_key(col, where, line)
            if len(set(header)) != len(header):
                raise ConfigError("a column appears twice in the manifest header", source=where, line=line)
            continue
        if len(cells) > len(header):
            raise ConfigError(f"row has {len(cells)} cells, the header {len(header)} columns",
                              source=where, line=line)
        row: dict[str, Any] = {}
        extra: dict[str, Any] = {}
        for col, text_cell in zip(header, cells):
            text_cell = text_cell.strip()
            if not text_cell:
                continue
            if col.lower() in _ROW_KEYS[:-1]:
                row[col.lower()] = text_cell
            else:
                extra[col] = _cell(text_cell, where, line)
        out.append(_row_spec(row, folder, base_configs, where, line, extra))
    if header is None:
        raise ConfigError("the manifest is empty", source=where)
    return out


# ---------------------------------------------------------------------------------------------
# config layers and fingerprints

def _absolutise(data: dict, folder: Path) -> dict:
    """A copy of a config dict with its input paths made absolute against ``folder``."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for section in ("imu", "gnss", "mag", "odometry"):
        block = out.get(section)
        if isinstance(block, dict) and isinstance(block.get("file"), str) and block["file"] != "-":
            p = Path(block["file"]).expanduser()
            block["file"] = str(p if p.is_absolute() else (folder / p).absolute())
    return out


def _over(base: dict, top: dict) -> dict:
    """``top`` over ``base``, section by section (top wins)."""
    from insproc.io.configfile import merge_sections

    return merge_sections(base, top)


def config_data(spec: LogSpec) -> tuple[dict, list[tuple[str, dict[str, int]]]]:
    """The merged config dict of a log (input paths absolute) and the line maps of its files.

    Returns
    -------
    data : dict
        Config files, lowest first, then the overrides.
    files : list of (path, key lines)
        The config files, top first (for addressing a bad key to the file that set it).

    Raises
    ------
    ConfigError
        A config file that is missing or not a valid config file.
    """
    merged: dict = {}
    files: list[tuple[str, dict[str, int]]] = []
    for path in spec.configs:
        data, lines = load_config_file(path)
        merged = _over(merged, _absolutise(data, Path(path).absolute().parent))
        files.insert(0, (path, lines))
    return merge_overrides(merged, dict(spec.overrides)), files


def sha256_file(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    if not _regular(Path(path)):
        raise ConfigError("not a regular file (a FIFO, device or folder)", source=str(path))
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _file_sha(path: Any) -> str | None:
    if not isinstance(path, str) or path == "-" or not _regular(Path(path)):
        return None
    try:
        return sha256_file(path)
    except OSError:
        return None


def _canonical_sha(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def fingerprint(spec: LogSpec, *, plots: bool) -> dict[str, Any]:
    """What a log's results depend on: the insproc version, the SHA-256 of the effective config
    dict and of every input file and the reference, and the output options.  Never raises: an
    unreadable config is fingerprinted by the bytes of its files, a missing input as None."""
    try:
        data, _ = config_data(spec)
        config_sha = _canonical_sha(data)
    except ConfigError:
        data = dict(spec.overrides)
        config_sha = "files:" + _canonical_sha([[p, _file_sha(p)] for p in spec.configs] +
                                               [dict(spec.overrides)])
    inputs: dict[str, str | None] = {}
    for section in ("imu", "gnss", "mag"):
        block = data.get(section) if isinstance(data, dict) else None
        path = block.get("file") if isinstance(block, dict) else data.get(f"{section}.file")
        if path is not None:
            inputs[section] = _file_sha(path)
    if spec.reference is not None:
        inputs["reference"] = _file_sha(spec.reference)
    return {"insproc": __version__, "config_sha256": config_sha, "inputs": inputs,
            "options": {"plots": bool(plots)}}
