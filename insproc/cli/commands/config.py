"""``insproc config show | validate``: the documented defaults, and checking a config."""

from __future__ import annotations

import click


@click.group("config")
def config_group() -> None:
    """Show the documented defaults or validate a run config."""


@config_group.command("show")
def show() -> None:
    """Print every config key with its default and meaning (YAML)."""
    from insproc.pipeline.config import defaults_yaml

    click.echo(defaults_yaml(), nl=False)


@config_group.command("validate")
@click.argument("config", type=click.Path(dir_okay=False))
def validate(config: str) -> None:
    """Check CONFIG as `insproc run` does before it reads a log: keys, values, units, column
    maps, the nested blocks (imu.errors, pdr.coefficients, ahrs), that the input files exist
    and that the keys fit together (the filter's mechanization and noise model, the clock
    offset's GNSS log, autotune); exit 2 with the first problem."""
    from insproc.cli.common import load_run_config, readdress_key
    from insproc.errors import ConfigError
    from insproc.cli.common import validate_before_data

    cfg = load_run_config(config, {}, {})
    try:
        validate_before_data(cfg)
    except ConfigError as exc:
        raise readdress_key(exc, config, {}) from None
    click.echo(f"{config}: ok")
