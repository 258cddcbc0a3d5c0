"""The logs of a command, read and checked as ``insproc run`` reads and checks them.

Every command that takes a log (``run``, ``ahrs``, ``pdr``, ``magcal``, ``allan``, ``check``,
``align``) goes through here, so that a log reads the same everywhere:

- its positional argument may be the log itself: a CSV log (``insproc allan static.csv``), an
  MCAP file or a ROS bag (ROS 1 ``.bag``, ROS 2 bag folder, ``.db3``) as for
  ``insproc run log.bag`` (:func:`log_argument`, :func:`is_log`);
- message logs are decoded once for all their inputs (:func:`insproc.io.mcap_input.mcap_readers`),
  the messages they drop said as ``dropped_message`` events;
- a CSV log that the strict reader refuses for bad records (NaN, a repeated or decreasing
  time, an unreadable line) is read again with those records left out, as the run does
  (:func:`insproc.cli.commands.run._read_or_repair`);
- the input checks of the run (``integrity.input_checks``, :func:`insproc.pipeline.run.input_checks`)
  leave out the same samples, and what was left out or bridged is said as the run says it:
  one finding per kind, with the file and the line of its first record
  (:func:`checked_logs`; the command prints them with
  :func:`insproc.cli.common.finish_with_findings`: one ``insproc: warning:`` line each on
  stderr, exit status 1 when records were left out).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["is_log", "log_argument", "CommandLogs", "read_logs", "checked_logs", "OWN_FIELD_TEST"]

#: the input checks' events that a command with its own magnetic field test ignores (align's
#: anomaly test, the AHRS's field gate, a calibration of the uncalibrated field): the run
#: leaves those samples out, these commands test and report them themselves
OWN_FIELD_TEST = ("mag_field",)


#: suffixes of a CSV log (plain or gzip) and of a YAML config
LOG_SUFFIXES = (".csv", ".csv.gz", ".txt", ".txt.gz", ".tsv", ".tsv.gz", ".dat", ".gz")
CONFIG_SUFFIXES = (".yaml", ".yml")


def is_log(path: str) -> bool:
    """True when a command's positional argument is a log rather than a YAML config.

    A message log (MCAP, ROS bag, also one named so that does not open) is one; so is a file
    named as a CSV log (``.csv``, ``.csv.gz``, ``.txt``, ``.tsv``, ``.dat``, any ``.gz``).  A
    ``.yaml`` or ``.yml`` file, ``-`` and a path that does not exist are not (the config
    reader says what is wrong with them).  Any other file is a log when it is gzip-compressed or when its first line that is
    neither blank nor a ``#`` comment has no ``key:`` of a YAML mapping (a CSV header or a
    row of numbers).
    """
    import os

    from insproc.io.mcap_input import is_mcap

    name = str(path)
    if is_mcap(name):
        return True
    if name == "-" or not os.path.exists(name) or os.path.isdir(name):
        return False
    lower = name.lower()
    if lower.endswith(CONFIG_SUFFIXES):
        return False
    if lower.endswith(LOG_SUFFIXES):
        return True
    if not os.path.isfile(name):
        return True                             # a FIFO or a device: the reader refuses it
    try:
        with open(name, "rb") as f:
            head = f.read(65536)
    except OSError:
        return False
    if head[:2] == b"\x1f\x8b":
        return True
    import re

    lines = head.splitlines()
    if len(head) == 65536 and len(lines) > 1:
        lines = lines[:-1]                      # the last line read may be cut short
    for raw in lines:
        line = raw.decode("utf-8", "replace").strip()
        if not line or line.startswith(("#", "---", "%")):
            continue
        return re.match(r"^[\w.\-\"' ]+:(\s|$)", line) is None
    return False


def log_argument(config: str | None, overrides: dict, origin: dict[str, str],
                 key: str = "imu.file") -> str | None:
    """The config path of a command whose positional argument may be the log itself.

    When ``config`` is a log (:func:`is_log`: a CSV log, an MCAP file, a ROS bag), it
    becomes the input ``key`` (``imu.file``; ``mag.file`` for ``magcal``) unless the command
    line gives that input too, and there is no config file: returns None.  Otherwise
    returns ``config`` unchanged.
    """
    if config is None or not is_log(config):
        return config
    overrides.setdefault(key, config)
    origin.setdefault(key, "CONFIG")
    return None


@dataclass
class CommandLogs:
    """The logs of a command as read (before the input checks).

    Attributes
    ----------
    cfg : RunConfig
        The config, the message logs named as the files of the inputs found in them and
        their mountings applied (:func:`insproc.io.mcap_input.mcap_readers`).
    imu, gnss, mag, odometry : containers or None
    events : list of IntegrityEvent
        The readers' events: records left out of a repaired CSV log, messages dropped.
    rows : dict
        Per CSV input, the line of each record (for the findings' lines).
    """

    cfg: Any
    imu: Any = None
    gnss: Any = None
    mag: Any = None
    odometry: Any = None
    events: list = field(default_factory=list)
    rows: dict = field(default_factory=dict)


def read_logs(cfg, *, imu: bool = True, gnss: bool = True, mag: bool = True,
              strapdown: bool = True) -> CommandLogs:
    """Read the configured inputs (those asked for) as ``insproc run`` reads them, and check
    them physically as the run does (:func:`insproc.integrity.physical.check_physical`: the
    refusals raise, the findings join ``events``; ``strapdown`` False: a command that does
    not integrate the IMU, whose rate is then no finding).

    Raises
    ------
    DataError
        An input that cannot be read, or a CSV log that cannot be repaired (the strict
        reader's error), or one the run refuses (units, no IMU samples, GNSS sigmas).
    """
    from insproc.cli.commands.run import _read_or_repair
    from insproc.io.csv import read_gnss, read_imu, read_mag
    from insproc.io.mcap_input import mcap_readers, message_drop_events

    cfg, r_imu, r_gnss, r_mag, odometry = mcap_readers(cfg, read_imu, read_gnss, read_mag)
    out = CommandLogs(cfg=cfg, odometry=odometry, events=list(message_drop_events(cfg)))
    tb = {"bases": {}, "max_bridge": float(cfg["integrity.max_bridge"])}    # sensors.timebase
    if imu and cfg.imu.file is not None:
        out.imu = _read_or_repair(r_imu, "imu", cfg.imu, out.events, out.rows, **tb)
    if gnss and cfg.gnss.file is not None:
        out.gnss = _read_or_repair(r_gnss, "gnss", cfg.gnss, out.events, out.rows, **tb)
    if mag and cfg.mag.file is not None:
        out.mag = _read_or_repair(r_mag, "mag", cfg.mag, out.events, out.rows, **tb)
    from insproc.integrity.timebase import settle

    logs, more = settle(tb["bases"], {"imu": out.imu, "gnss": out.gnss, "mag": out.mag},
                        max_bridge=tb["max_bridge"])
    out.imu, out.gnss, out.mag = logs["imu"], logs["gnss"], logs["mag"]
    out.events += more
    if imu or out.gnss is not None:
        from dataclasses import replace

        from insproc.pipeline.run import physical_checks
        from insproc.pipeline.config import InputConfig

        found = physical_checks(out.cfg if imu else replace(out.cfg, imu=InputConfig()),
                               out.imu if imu else None, out.gnss, rows=out.rows,
                               mag=out.mag)
        out.events += found if strapdown else [e for e in found if e.type != "sample_rate"]
    return out


@dataclass
class CheckedLogs:
    """The logs after the input checks, and what the command says about them.

    Attributes
    ----------
    imu, gnss, mag : containers or None
        Without the samples the input checks leave out (the IMU inside the time window).
    findings : list
        :class:`insproc.cli.commands.run.Located`: one per kind of record left out, gap
        bridged or erroneous input, with the file and the line of its first record; and the
        guard's ``inputs_left_out`` when most of an input was left out.
    checks : InputCheckReport or None
        The input checks' report (None with ``integrity.input_checks: false``).
    """

    imu: Any
    gnss: Any
    mag: Any
    findings: list
    checks: Any = None


def checked_logs(logs: CommandLogs, *, ignore: tuple[str, ...] = ()) -> CheckedLogs:
    """The input checks of ``insproc run`` on a command's logs: the same samples left out and
    the same findings (:func:`insproc.pipeline.run.run_findings` of the inputs), located in
    their files as the run locates them.

    With ``integrity.input_checks: false`` nothing more is left out and the readers' events
    alone are said (as in the run).  ``ignore``: event types of the checks that neither
    leave samples out nor are said (:data:`OWN_FIELD_TEST`).
    """
    from types import SimpleNamespace

    from insproc.cli.commands.run import _located
    from insproc.integrity.guard import check_left_out, input_summaries
    from insproc.integrity.inputs import exclusion_mask
    from insproc.pipeline.run import _exclude, _left_out, guard_thresholds, input_checks

    cfg = logs.cfg
    imu, gnss, mag = logs.imu, logs.gnss, logs.mag
    if imu is not None and (cfg.start is not None or cfg.end is not None):
        inside = imu.between(cfg.start, cfg.end)
        imu = inside if len(inside) >= 2 else imu      # the command says what is too short
    checks = None
    left_out: dict = {}
    events = list(logs.events)
    if cfg["integrity.input_checks"]:
        checks = input_checks(cfg, imu, gnss, mag, tuple(logs.events))
        if ignore:
            from dataclasses import replace

            checks = replace(checks, events=tuple(e for e in checks.events
                                                  if e.type not in ignore))
        events = list(checks.events)
        before = (imu, gnss, mag)
        if imu is not None:
            imu, gnss, mag = _exclude(checks, imu, gnss, mag)
        else:                           # a magnetometer (or GNSS) log alone
            gnss, mag = (None if x is None else x.take(~exclusion_mask(checks.events, name, x.time))
                         for name, x in (("gnss", gnss), ("mag", mag)))
        left_out = _left_out(logs.events, *((name, b, a) for name, b, a in
                                            zip(("imu", "gnss", "mag"), before, (imu, gnss, mag))))
    from insproc.pipeline.run import TIME_BASE_REPAIRS

    found = input_summaries(e for e in events if e.type not in TIME_BASE_REPAIRS)
    found += [e for e in events if e.type in TIME_BASE_REPAIRS]     # as run says them
    if cfg["integrity.guard"]:
        found += check_left_out(left_out, events, thresholds=guard_thresholds(cfg))
    result = SimpleNamespace(findings=found, info={})
    located = _located(result, {"imu": imu, "gnss": gnss, "mag": mag}, logs.rows)
    return CheckedLogs(imu=imu, gnss=gnss, mag=mag, findings=located, checks=checks)
