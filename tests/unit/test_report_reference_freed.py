"""The run's report of a trajectory in pieces lets the reference go once it is compared:
the statistics and figures come after (their temporaries not on top of a 4 h truth), and
are those of a report that keeps it."""

from __future__ import annotations

import weakref

import insproc.report.metrics as metrics
from insproc.report.document import build_report
from insproc.timeseries import Trajectory
from tests.unit.test_report_chunked import OUTAGES, Protected, run_result  # noqa: F401


def test_the_reference_is_let_go_before_the_statistics(run_result, monkeypatch):  # noqa: F811
    res, truth = run_result
    box = [Trajectory.concatenate([truth])]      # a copy that only the box holds
    alive = weakref.ref(box[0])
    let_go: list[bool] = []
    error_stats = metrics.error_stats

    def watched(*args, **kwargs):
        let_go.append(alive() is None)
        return error_stats(*args, **kwargs)

    monkeypatch.setattr(metrics, "error_stats", watched)
    # explicit keywords, as the run passes it (a ** dict would hold the reference)
    report = build_report(Protected(res.trajectory), reference=box.pop(), figures=True,
                          outages=OUTAGES, states=res.epochs, innovations=res.innovations)
    args = dict(outages=OUTAGES, states=res.epochs, innovations=res.innovations)
    assert let_go == [True]
    monkeypatch.setattr(metrics, "error_stats", error_stats)
    kept = build_report(Protected(res.trajectory), reference=truth, figures=False, **args)
    for key in ("comparison", "inputs", "protection", "diagnostics"):
        assert report.sections[key] == kept.sections[key], key
    assert report.sections["comparison"]["stats"]["position"]["horizontal"]["rms_m"] < 1.0
    assert {"track", "position_error", "attitude_error"} <= {f.name for f in report.figures}
