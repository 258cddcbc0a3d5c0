"""Reading run configs from YAML safely, keeping the line of every key for messages.

Configs are data: ``yaml.safe_load`` semantics (no Python objects), and in addition no
aliases/anchors (they can expand a small file into a huge structure) and no explicit
non-standard tags.  The file size is bounded, and so are the nesting of mappings and lists
(:data:`MAX_NESTING`), of brackets inside a text value (unit expressions are parsed
recursively) and the size of integers (every number must fit a float).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import yaml

from insproc.errors import ConfigError
from insproc.io.limits import read_input

__all__ = ["load_config_file", "line_of", "MAX_CONFIG_BYTES"]

#: Larger config files are refused (a config is a few kB).
MAX_CONFIG_BYTES = 1 << 20
#: Deepest nesting of mappings and lists, and of brackets in a text value.
MAX_NESTING = 64


def _key_lines(node: yaml.Node, prefix: str, out: dict[str, int]) -> None:
    """Record the line of every key path: ``a.b`` for mappings, ``a[0].b`` for list items."""
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode):
                path = prefix + str(k.value)
                out.setdefault(path, k.start_mark.line + 1)
                _key_lines(v, path + ".", out)
    elif isinstance(node, yaml.SequenceNode):
        base = prefix[:-1] if prefix.endswith(".") else prefix
        for i, item in enumerate(node.value):
            path = f"{base}[{i}]"
            out.setdefault(path, item.start_mark.line + 1)
            _key_lines(item, path + ".", out)


def _refuse_duplicates(node: yaml.Node, name: str, prefix: str = "") -> None:
    """A key given twice in one mapping is refused at its second line (YAML itself keeps the
    last silently: a section written twice would lose the first's keys)."""
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode):
                key = str(k.value)
                if key in seen:
                    raise ConfigError(f"key {prefix + key!r} is given twice (first at line "
                                      f"{seen[key]}); YAML would keep only the last",
                                      source=name, line=k.start_mark.line + 1)
                seen[key] = k.start_mark.line + 1
                _refuse_duplicates(v, name, prefix + key + ".")
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _refuse_duplicates(item, name, prefix)


def line_of(key: str, key_lines: dict[str, int]) -> int | None:
    """The line of ``key`` or of its nearest enclosing key (``a.b[2].c`` -> ``a.b[2]`` -> ``a.b``)."""
    probe = key
    while probe:
        if probe in key_lines:
            return key_lines[probe]
        cut = max(probe.rfind("."), probe.rfind("["))
        probe = probe[:cut] if cut > 0 else ""
    return None


def load_config_file(path: str | Path) -> tuple[dict[str, Any], dict[str, int]]:
    """Load a YAML run config.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    data : dict
        The config as nested dicts (empty for an empty file).
    key_lines : dict of str -> int
        1-based line of each dotted key path (``gnss.lever_arm``), for error messages.

    Raises
    ------
    ConfigError
        File missing or unreadable, too large, not valid YAML, uses aliases or tags, gives a
        key twice in one mapping, or is not a mapping; with the file name and line.
    """
    p = Path(path)
    name = str(path)
    try:
        size = p.stat().st_size
        if p.is_dir():
            raise ConfigError("is a directory, not a config file", source=name)
        if size > MAX_CONFIG_BYTES:
            raise ConfigError(f"config file is {size} bytes; the limit is {MAX_CONFIG_BYTES}", source=name)
        raw = read_input(p, MAX_CONFIG_BYTES, "config file", text=False)[1]
    except FileNotFoundError:
        raise ConfigError("config file not found", source=name) from None
    except PermissionError:
        raise ConfigError("permission denied", source=name) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a config file", source=name) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError("not UTF-8 text", source=name, line=line) from None
    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise ConfigError("YAML aliases are not allowed in a config", source=name,
                                  line=event.start_mark.line + 1)
            tag = getattr(event, "tag", None)
            if tag and not tag.startswith("tag:yaml.org,2002:") and tag != "!":
                raise ConfigError(f"YAML tag {tag!r} is not allowed in a config", source=name,
                                  line=event.start_mark.line + 1)
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_NESTING:
                    raise ConfigError(f"mappings and lists are nested more than {MAX_NESTING} "
                                      "levels deep", source=name, line=event.start_mark.line + 1)
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except RecursionError:
        raise ConfigError("the YAML is nested too deeply", source=name) from None
    except (ValueError, TypeError, AttributeError, OverflowError, IndexError, KeyError) as exc:
        # PyYAML's constructors raise these for explicitly tagged values it cannot build
        # (!!timestamp null, !!int x) and for integers beyond Python's digit limit
        raise ConfigError("invalid YAML: a value cannot be read as its tag or form says "
                          f"({type(exc).__name__})", source=name) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = exc.problem or exc.context or "invalid YAML"
        raise ConfigError(f"invalid YAML: {problem}", source=name, line=line) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"invalid YAML: {exc}", source=name) from None
    if data is None:
        return {}, {}
    if not isinstance(data, dict):
        raise ConfigError("a config must be a mapping of sections (imu, gnss, init, ...)", source=name, line=1)
    lines: dict[str, int] = {}
    if node is not None:
        _refuse_duplicates(node, name)
        _key_lines(node, "", lines)
    _check_values(data, name, lines)
    return data, lines


def _bracket_depth(text: str) -> int:
    depth = deepest = 0
    for ch in text:
        if ch in "([{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in ")]}":
            depth = max(0, depth - 1)
    return deepest


def _check_values(data: Any, name: str, key_lines: dict[str, int]) -> None:
    """Refuse integers too large for a float and texts with brackets nested too deeply."""
    stack: list[tuple[str, Any]] = [("", data)]
    while stack:
        path, value = stack.pop()
        if isinstance(value, dict):
            stack.extend((f"{path}.{k}" if path else str(k), v) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((f"{path}[{i}]", v) for i, v in enumerate(value))
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > sys.float_info.max:
            raise ConfigError(f"{path}: the number {str(value)[:20]}... is too large",
                              source=name, line=line_of(path, key_lines))
        elif isinstance(value, str) and _bracket_depth(value) > MAX_NESTING:
            raise ConfigError(f"{path}: brackets are nested more than {MAX_NESTING} levels deep",
                              source=name, line=line_of(path, key_lines))


def merge_sections(base: dict, top: dict) -> dict:
    """``top`` over ``base``, section by section (top wins); the inputs are not modified."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out
