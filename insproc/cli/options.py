"""Options shared by several commands, and the helpers that turn them into config overrides."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import click

#: (option name, config key, help) of the input options that override a config.
INPUT_OVERRIDES = (
    ("--imu", "imu.file", "IMU log (overrides imu.file)."),
    ("--gnss", "gnss.file", "GNSS solutions (overrides gnss.file)."),
    ("--mag", "mag.file", "Magnetometer log (overrides mag.file)."),
    ("--odometry", "odometry.file", "Wheel odometry CSV (overrides odometry.file)."),
    ("--imu-grade", "imu.grade", "IMU grade preset name (overrides imu.grade)."),
    ("--lever-arm", "gnss.lever_arm", "Antenna lever arm x,y,z [m], body FRD."),
    ("--init-pos", "init.position", "Initial lat,lon [deg],height [m]."),
    ("--init-vel", "init.velocity", "Initial velocity n,e,d [m/s]."),
    ("--init-att", "init.attitude", "Initial roll,pitch,yaw [deg]."),
    ("--start", "time.start", "Process from this time [s]."),
    ("--end", "time.end", "Process up to this time [s]."),
    ("--output-rate", "output.rate", "Trajectory output rate [Hz] (default: IMU rate)."),
    ("--platform", "platform", "Platform preset (configs/platforms): car, pedestrian-foot, ..."),
)
PATH_KEYS = {"imu.file", "gnss.file", "mag.file", "odometry.file"}


def _param_name(option: str) -> str:
    return option.lstrip("-").replace("-", "_")


def input_options(func):
    """Decorate a command with every option of :data:`INPUT_OVERRIDES`."""
    for option, _key, help_text in reversed(INPUT_OVERRIDES):
        func = click.option(option, _param_name(option), default=None, metavar="VALUE",
                            help=help_text)(func)
    return func


def collect_overrides(params: dict) -> tuple[dict[str, object], dict[str, str]]:
    """Config overrides from the command-line values, and the option that set each key.

    Paths are made absolute against the working directory (config paths are relative to the
    config file instead).  Comma lists stay strings: the config layer parses them with units.
    """
    overrides: dict[str, object] = {}
    origin: dict[str, str] = {}
    for option, key, _ in INPUT_OVERRIDES:
        value = params.get(_param_name(option))
        if value is None:
            continue
        if key in PATH_KEYS and value != "-":
            value = str(Path(value).expanduser().absolute())
        overrides[key] = value
        origin[key] = option
    return overrides, origin


def progress_enabled(ctx: click.Context, quiet: bool) -> bool:
    """Progress bars only on an interactive stderr and without --quiet."""
    root_quiet = bool(ctx.find_root().obj and ctx.find_root().obj.get("quiet"))
    return not quiet and not root_quiet and sys.stderr.isatty()


@contextmanager
def progress_bar(enabled: bool, label: str) -> Iterator:
    """A callback ``(done, total)`` that drives a click progress bar on stderr (or nothing)."""
    if not enabled:
        yield None
        return
    state: dict = {"bar": None, "last": 0}
    bar_cm = None

    def update(done: int, total: int) -> None:
        nonlocal bar_cm
        if state["bar"] is None:
            bar_cm = click.progressbar(length=total, label=label, file=sys.stderr)
            state["bar"] = bar_cm.__enter__()
        state["bar"].update(done - state["last"])
        state["last"] = done

    try:
        yield update
    finally:
        if bar_cm is not None:
            bar_cm.__exit__(None, None, None)
