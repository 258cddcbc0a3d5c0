"""The ``insproc`` command group: global options, logging, and the error contract.

Errors a user can cause (:class:`insproc.errors.InsprocError`) are printed as one line on
stderr, ``insproc: error: <file>:<line>: <message> (<hint>)``, with exit status 2.  A command
that finishes with findings of severity error (insproc.cli.common.finish_with_findings)
prints one ``insproc: warning:`` line each and exits with 1.  Anything else is a bug: the
traceback is shown (exit status 1).

An interrupt (Ctrl-C, SIGINT) prints ``insproc: interrupted`` and exits with 130; SIGTERM is
turned into :class:`Terminated`, a ``KeyboardInterrupt``, so that it takes the same clean-up
path (staged outputs removed, the earlier outputs left as they were), then prints
``insproc: terminated`` and exits with 143 (128 + 15).
"""

from __future__ import annotations

import logging
import signal
import sys


def _outside_command(signum, _frame) -> None:
    """SIGINT or SIGTERM before a command began or after it ended: nothing to clean up."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    interrupted = signum == signal.SIGINT
    os.write(2, b"insproc: interrupted\n" if interrupted else b"insproc: terminated\n")
    os._exit(130 if interrupted else 143)


def _console_script_signals() -> None:
    """The console script says and exits on SIGINT and SIGTERM from its first moments (an
    ignored SIGINT, as in a background job, stays ignored)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _outside_command)


def _is_console_script() -> bool:
    """The ``insproc`` script's own process (not a worker it spawned: those get its argv)."""
    mp = sys.modules.get("multiprocessing")
    child = "__mp_main__" in sys.modules or (mp is not None and mp.parent_process() is not None)
    return bool(sys.argv) and sys.argv[0].rsplit("/", 1)[-1] == "insproc" and not child


if _is_console_script():
    _console_script_signals()


import click  # after the handlers: a Ctrl-C while click loads is said too

from insproc import __version__
from insproc.errors import InsprocError

COMMANDS = {
    "allan": "insproc.cli.commands.allan:allan_command",
    "align": "insproc.cli.commands.align:align_command",
    "ahrs": "insproc.cli.commands.ahrs:ahrs_command",
    "batch": "insproc.cli.commands.batch:batch_command",
    "check": "insproc.cli.commands.check:check_command",
    "inspect": "insproc.cli.commands.inspect:inspect_command",
    "convert": "insproc.cli.commands.convert:convert_command",
    "magcal": "insproc.cli.commands.magcal:magcal_command",
    "pdr": "insproc.cli.commands.pdr:pdr_command",
    "run": "insproc.cli.commands.run:run_command",
    "config": "insproc.cli.commands.config:config_group",
    "simulate": "insproc.cli.commands.simulate:simulate_command",
    "predict": "insproc.cli.commands.predict:predict_command",
    "smooth": "insproc.cli.commands.smooth:smooth_command",
    "report": "insproc.cli.commands.report:report_command",
}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread where the signal found it."""


def _on_sigterm(signum, _frame) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)     # once: the clean-up runs undisturbed
    raise Terminated()


#: Set while a command runs in this process: its forked children leave the interrupts to it.
_in_command = False
_fork_hook_registered = False


def _after_fork_in_child() -> None:
    """A child forked by a command (the report's figures): Ctrl-C and SIGTERM are for the
    command, which discards the child's work; the child dies with it."""
    if not _in_command:
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from insproc.pipeline.lifetime import die_with_parent

    die_with_parent()


def _unraisable(hook):
    """An interrupt that landed in a callback Python cannot raise from (a weakref's, a
    ``__del__``) is sent again a moment later, so it is not lost nor shown as a traceback."""
    def handle(unraisable) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, KeyboardInterrupt):
            import os
            import threading

            sig = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
            if sig == signal.SIGTERM:
                handle_sigterm()
            threading.Timer(0.01, os.kill, (os.getpid(), sig)).start()
            return
        hook(unraisable)
    return handle


def handle_sigterm():
    """SIGTERM raises :class:`Terminated` in the main thread; returns the handler it
    replaced (None elsewhere: only the main thread can set one)."""
    try:
        return signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:      # not the main thread
        return None


def _show_versions(ctx: click.Context, _param: click.Parameter, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    import platform
    from importlib.metadata import PackageNotFoundError, version

    click.echo(f"insproc {__version__}")
    click.echo(f"python {platform.python_version()} ({sys.executable})")
    for pkg in ("numpy", "scipy", "numba", "polars", "click", "pyyaml", "mcap", "matplotlib"):
        try:
            click.echo(f"{pkg} {version(pkg)}")
        except PackageNotFoundError:
            click.echo(f"{pkg} not installed")
    ctx.exit(0)


class InsprocGroup(click.Group):
    """Lazy subcommands (heavy imports only when a command runs) and one-line errors."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        module = __import__(module_name, fromlist=[attr])
        return getattr(module, attr)

    def invoke(self, ctx: click.Context):
        import os

        global _in_command, _fork_hook_registered
        previous = handle_sigterm()
        previous_int = signal.getsignal(signal.SIGINT)
        if previous_int is _outside_command:        # Ctrl-C raises KeyboardInterrupt now
            signal.signal(signal.SIGINT, signal.default_int_handler)
        previous_hook = sys.unraisablehook
        sys.unraisablehook = _unraisable(previous_hook)
        if not _fork_hook_registered and hasattr(os, "register_at_fork"):
            os.register_at_fork(after_in_child=_after_fork_in_child)
            _fork_hook_registered = True
        _in_command = True
        try:
            return super().invoke(ctx)
        except InsprocError as exc:
            click.echo(f"insproc: error: {exc}", err=True)
            ctx.exit(2)
        except click.UsageError as exc:     # a bad option value: one line, as every refusal
            if type(exc).__name__ == "NoArgsIsHelpError":
                raise
            path = exc.ctx.command_path if exc.ctx is not None else "insproc"
            click.echo(f"insproc: error: {path}: {exc.format_message()} "
                       f"(see '{path} --help')", err=True)
            ctx.exit(2)
        except OSError as exc:  # disk full, permissions, ...: the environment, not a bug
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"insproc: error: {where}{exc.strerror or exc}", err=True)
            ctx.exit(2)
        except Terminated:
            click.echo("insproc: terminated", err=True)
            ctx.exit(143)
        except KeyboardInterrupt:
            click.echo("insproc: interrupted", err=True)
            ctx.exit(130)
        finally:
            _in_command = False
            sys.unraisablehook = previous_hook
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
            if previous_int is _outside_command:
                signal.signal(signal.SIGINT, previous_int)


class _LowerLevelFormatter(logging.Formatter):
    """``insproc: warning: ...`` as the findings' lines, not ``insproc: WARNING: ...``."""

    def format(self, record: logging.LogRecord) -> str:
        record = logging.makeLogRecord(record.__dict__)
        record.levelname = record.levelname.lower()
        return super().format(record)


@click.group(cls=InsprocGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="insproc")
@click.option("--show-versions", is_flag=True, expose_value=False, is_eager=True,
              callback=_show_versions, help="Show the versions of insproc and its dependencies.")
@click.option("-v", "--verbose", count=True, help="More log output on stderr (repeatable).")
@click.option("-q", "--quiet", "quiet_count", count=True,
              help="Less output on stderr (repeatable); also turns off progress bars.")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet_count: int) -> None:
    """Post-process inertial navigation logs: align, integrate, filter, smooth, report.

    \b
    Exit status (every command):
      0  finished, no finding of severity error
      1  finished, everything written, with findings a user must see (a suspect solution,
         records with NaN left out, a refused heading): one "insproc: warning:" line each
         on stderr, also with --quiet
      2  unusable input or config: one "insproc: error:" line naming the file, line and
         problem; nothing written
    (insproc check: 1 for warnings too; insproc batch: 1 for suspect logs or regressions
    against --baseline.)
    """
    level = max(logging.DEBUG, logging.WARNING - 10 * verbose + 10 * quiet_count)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_LowerLevelFormatter("insproc: %(levelname)s: %(message)s"))
    logging.basicConfig(level=level, handlers=[handler])
    ctx.ensure_object(dict)
    ctx.obj["quiet"] = quiet_count > 0


def main() -> None:  # pragma: no cover - console entry point
    cli(prog_name="insproc")


if __name__ == "__main__":  # pragma: no cover
    main()
