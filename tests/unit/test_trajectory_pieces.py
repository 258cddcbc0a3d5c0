"""read_trajectory of a long plain file in pieces: the same arrays and errors as the whole read."""

import numpy as np
import pytest

import insproc.io.csv as csv_io
from insproc.errors import DataError
from insproc.timeseries import Trajectory


def _truth(n: int, sigmas: bool) -> Trajectory:
    rng = np.random.default_rng(3)
    t = 1000.0 + 0.005 * np.arange(n)
    euler = np.column_stack([0.1 * np.sin(t / 7), 0.05 * np.cos(t / 11), np.unwrap(t / 30) % 6.0 - 3.0])
    return Trajectory(time=t, L_b=np.radians(51.5) + 1e-7 * np.cumsum(rng.normal(size=n)),
                      lambda_b=np.radians(-0.1) + 1e-7 * np.cumsum(rng.normal(size=n)),
                      h_b=50 + rng.normal(size=n), v_eb_n=rng.normal(size=(n, 3)),
                      C_b_n=csv_io.euler_to_dcm(euler),
                      sigma_r_n=np.abs(rng.normal(size=(n, 3))) if sigmas else None,
                      extra={"quality": rng.integers(0, 3, n).astype(float)} if sigmas else {})


@pytest.fixture(scope="module", params=[False, True], ids=["plain", "sigmas+extra"])
def written(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("traj") / "truth.csv"
    csv_io.write_trajectory(_truth(20000, request.param), path)
    return path


def _read(path, piece_bytes, monkeypatch):
    monkeypatch.setattr(csv_io, "TRAJECTORY_PIECE_BYTES", piece_bytes)
    return csv_io.read_trajectory(path)


def test_pieces_equal_the_whole_read(written, monkeypatch):
    size = written.stat().st_size
    whole = _read(written, 1 << 40, monkeypatch)
    pieces = _read(written, size // 9, monkeypatch)         # nine pieces and a bit
    assert csv_io._read_trajectory_pieces(written, None) is not None    # the pieced path ran
    for name in ("time", "L_b", "lambda_b", "h_b", "v_eb_n", "C_b_n", "sigma_r_n"):
        a, b = getattr(whole, name), getattr(pieces, name)
        assert (a is None) == (b is None)
        if a is not None:
            assert a.shape == b.shape and np.array_equal(a.view(np.uint8), b.view(np.uint8)), name
    assert whole.extra.keys() == pieces.extra.keys()
    for k in whole.extra:
        assert np.array_equal(whole.extra[k], pieces.extra[k])
    assert len(pieces) == 20000


@pytest.mark.parametrize("damage", ["time_back_at_a_piece_end", "text_cell", "blank_lines"])
def test_damage_is_said_as_by_the_whole_read(tmp_path, monkeypatch, damage):
    path = tmp_path / "truth.csv"
    csv_io.write_trajectory(_truth(20000, False), path)
    lines = path.read_text().splitlines(keepends=True)
    size = path.stat().st_size
    piece = size // 9
    # the row that starts the second piece: the first line starting at or after `piece`
    pos, k = 0, 0
    while pos < piece:
        pos += len(lines[k])
        k += 1
    if damage == "time_back_at_a_piece_end":
        lines[k] = lines[k - 2].split(",")[0] + lines[k][lines[k].index(","):]
    elif damage == "text_cell":
        lines[k + 5] = lines[k + 5].replace(",", ",x", 1)
    else:
        lines.insert(k + 3, "\n\n")
    path.write_text("".join(lines))
    monkeypatch.setattr(csv_io, "TRAJECTORY_PIECE_BYTES", 1 << 40)
    try:
        expected = csv_io.read_trajectory(path)
    except DataError as exc:
        expected = exc
    monkeypatch.setattr(csv_io, "TRAJECTORY_PIECE_BYTES", piece)
    try:
        got = csv_io.read_trajectory(path)
    except DataError as exc:
        got = exc
    if isinstance(expected, DataError):
        assert isinstance(got, DataError) and str(got) == str(expected)
        assert f":{k + 1}:" in str(got) or damage != "time_back_at_a_piece_end"
    else:
        assert damage == "blank_lines" and np.array_equal(expected.time, got.time) \
            and len(got) == 20000


def test_read_as_pieces_is_the_whole_read_cut(written, monkeypatch):
    whole = _read(written, 1 << 40, monkeypatch)
    monkeypatch.setattr(csv_io, "TRAJECTORY_PIECE_BYTES", written.stat().st_size // 7)
    pieces = csv_io.read_trajectory_pieces(written)
    assert len(pieces) >= 7
    joined = Trajectory.concatenate(pieces)
    for name in ("time", "L_b", "lambda_b", "h_b", "v_eb_n", "C_b_n", "sigma_r_n"):
        a, b = getattr(whole, name), getattr(joined, name)
        assert (a is None) == (b is None) and (a is None or np.array_equal(a, b)), name
    assert whole.extra.keys() == joined.extra.keys()
    monkeypatch.setattr(csv_io, "TRAJECTORY_PIECE_BYTES", 1 << 40)   # short: one piece
    assert len(csv_io.read_trajectory_pieces(written)) == 1
