"""``insproc allan``: Allan deviation of a static IMU log and the noise spec it implies."""

from __future__ import annotations

import json

import click

from insproc.cli.options import collect_overrides, input_options

#: datasheet units of the written spec (insproc.sensors.grades keys)
_UNITS = {
    "gyroscope": {"noise": ("deg/sqrt(h)", 180 / 3.141592653589793 * 60.0),
                  "bias_random_walk": ("deg/h/sqrt(h)", 180 / 3.141592653589793 * 3600.0 * 60.0),
                  "bias_instability": ("deg/h", 180 / 3.141592653589793 * 3600.0)},
    "accelerometer": {"noise": ("ug/sqrt(Hz)", 1e6 / 9.80665),
                      "bias_random_walk": ("ug/s/sqrt(Hz)", 1e6 / 9.80665),
                      "bias_instability": ("ug", 1e6 / 9.80665)},
}


@click.command("allan")
@click.argument("config", required=False, type=click.Path())
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False),
              help="IMU spec YAML to write (datasheet units; usable as imu.errors of a run).")
@input_options
@click.option("--plot", "plot", type=click.Path(dir_okay=False), default=None,
              help="Write the Allan deviation curves and the fits as a PNG.")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--json", "as_json", is_flag=True, help="Print the fit as JSON on stdout.")
@click.pass_context
def allan_command(ctx: click.Context, config: str | None, output: str, plot: str | None, overwrite: bool,
                  as_json: bool, **params) -> None:
    """Allan deviation of a static IMU log (one curve per axis) and the fitted noise model:
    white noise, bias random walk and a Gauss-Markov bias instability, written as an IMU spec
    (white noise plus, per triad, the in-run bias term that dominates; all terms in --json).

    CONFIG is a run config or the log itself (a CSV IMU log, MCAP, ROS bag).  The log is read and checked as
    `insproc run` reads it; what the checks leave out is said on stderr, one line per kind,
    and the exit status is then 1."""
    from pathlib import Path

    import numpy as np
    import yaml

    from insproc.cli.common import finish_with_findings, load_run_config, require_imu
    from insproc.cli.logs import checked_logs, log_argument, read_logs
    from insproc.errors import DataError
    from insproc.io.outputs import OutputDir, config_inputs
    from insproc.sensors.allan import fit_noise_model, overlapping_adev

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc allan log.bag`: the log
    cfg = load_run_config(config, overrides, origin)
    require_imu(cfg)
    target = Path(output)
    out = OutputDir(target.parent if str(target.parent) else ".", overwrite=overwrite,
                    mode="files")
    out.check_free(target.name, *([Path(plot).name] if plot else []))
    out.refuse_inputs(config, *config_inputs(cfg))
    logs = read_logs(cfg, gnss=False, mag=False, strapdown=False)
    checked = checked_logs(logs)
    imu = checked.imu.between(cfg.start, cfg.end)
    if imu.duration < 60.0:
        raise DataError(f"{imu.duration:.1f} s of data: an Allan analysis needs a static log of "
                        "at least a minute (hours for the bias terms)", source=imu.source)
    f_b, w_b = imu.as_rates()
    dt = float(np.median(np.diff(imu.time)))
    curves: dict = {}
    spec: dict = {"name": "allan", "description": f"noise model fitted to the Allan deviation of "
                  f"{imu.source} ({imu.duration:.0f} s at {1 / dt:.4g} Hz)",
                  "gyroscope": {}, "accelerometer": {}}
    record: dict = {"source": imu.source, "duration_s": imu.duration, "rate_hz": 1.0 / dt, "axes": {}}
    for section, data in (("gyroscope", w_b), ("accelerometer", f_b)):
        values = {k: [] for k in ("noise", "bias_random_walk", "bias_instability")}
        taus = []
        for i, axis in enumerate("xyz"):
            tau, adev, edf = overlapping_adev(data[:, i], dt)
            fit = fit_noise_model(tau, adev, edf)
            curves[f"{section}_{axis}"] = (tau, adev, fit)
            for k in values:
                values[k].append(getattr(fit, k))
            taus.append(fit.bias_correlation_time)
            record["axes"][f"{section}_{axis}"] = {
                "noise_si": fit.noise, "bias_random_walk_si": fit.bias_random_walk,
                "bias_instability_si": fit.bias_instability,
                "bias_correlation_time_s": fit.bias_correlation_time,
                "adev_minimum": {"tau_s": fit.minimum[0], "adev_si": fit.minimum[1]},
                "fit_residual_rms_log10": fit.residual_rms}
        # insproc's model has one in-run bias process per triad: the Gauss-Markov one where it
        # stands out of the random walk at its own averaging time, else the random walk
        gm_wins = sum(0.62 * s_ > k_ * np.sqrt(1.89 * t_ / 3.0) for s_, k_, t_ in
                      zip(values["bias_instability"], values["bias_random_walk"], taus)) >= 2
        keys = ("noise", "bias_instability") if gm_wins else ("noise", "bias_random_walk")
        for k in keys:
            unit, scale = _UNITS[section][k]
            spec[section][k] = "[" + ", ".join(f"{v * scale:.6g}" for v in values[k]) + f"] {unit}"
        if gm_wins:
            spec[section]["bias_correlation_time"] = "[" + ", ".join(f"{t:.6g}" for t in taus) + "] s"
    record["spec"] = spec
    with out:
        with open(out.stage(target.name), "w", encoding="utf-8") as fh:
            fh.write("# IMU noise spec from `insproc allan`: use as imu.errors of a run config\n")
            fh.write(yaml.safe_dump(spec, sort_keys=False))
        if plot:
            _plot(curves, out.stage(Path(plot).name))
    if as_json:
        click.echo(json.dumps(record))
    else:
        for section in ("gyroscope", "accelerometer"):
            click.echo(f"{section}: " + "; ".join(f"{k} {v}" for k, v in spec[section].items()))
    finish_with_findings(ctx, checked.findings)


def _plot(curves: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import numpy as np
    from matplotlib.figure import Figure

    from insproc.sensors.allan import gm_avar

    fig = Figure(figsize=(11, 4.5), dpi=100)
    colors = ("#0072B2", "#E69F00", "#009E73")
    for j, (section, unit) in enumerate((("gyroscope", "rad/s"), ("accelerometer", "m/s^2"))):
        ax = fig.add_subplot(1, 2, j + 1)
        for i, axis in enumerate("xyz"):
            tau, adev, fit = curves[f"{section}_{axis}"]
            model = np.sqrt(fit.noise**2 / tau + fit.bias_random_walk**2 * tau / 3.0
                            + gm_avar(tau, fit.bias_instability, fit.bias_correlation_time))
            ax.loglog(tau, adev, "o", ms=3, color=colors[i], label=f"{axis}")
            ax.loglog(tau, model, "-", lw=1, color=colors[i])
        ax.set_xlabel("averaging time tau [s]")
        ax.set_ylabel(f"Allan deviation [{unit}]")
        ax.set_title(f"{section}: measured (dots) and fitted model (lines)", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.9, wspace=0.3)
    fig.savefig(path, format="png")
