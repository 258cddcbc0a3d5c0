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


def test_a_reference_in_pieces_is_let_go_as_the_comparison_passes(run_result):  # noqa: F811
    from insproc.report.metrics import ReferencePieces

    res, truth = run_result
    cuts = [0, 700, 2345, 2346, 5000, len(truth)]         # unequal, one of a single row
    pieces = ReferencePieces([truth.take(slice(a, b)) for a, b in zip(cuts[:-1], cuts[1:])])
    assert len(pieces) == len(truth) and pieces.take(slice(690, 2400)).time.size == 1710
    step = pieces.take(slice(3, None, 7))
    assert (step.time == truth.time[3::7]).all() and (step.C_b_n == truth.C_b_n[3::7]).all()
    args = dict(outages=OUTAGES, states=res.epochs, innovations=res.innovations, figures=False)
    kept = build_report(Protected(res.trajectory), reference=truth, **args)
    report = build_report(Protected(res.trajectory), reference=pieces, **args)
    for key in ("comparison", "inputs", "protection", "diagnostics"):
        assert report.sections[key] == kept.sections[key], key
    # every piece the trajectory passed was let go; the last ones it still needed are kept
    assert pieces.pieces[:3] == [None] * 3 and pieces.pieces[-1] is not None
