"""The RTS backward pass equals batch least squares on a linear-Gaussian model.

Constant-velocity model in one axis, position measured every epoch but in a gap, run as a
closed-loop filter (the estimate is kept in a nominal state and the error state reset after
every update), exactly as the navigation filter stores it.  The batch solution minimises
the prior, process-noise and measurement terms over all states at once; RTS must give the
same means and the same marginal covariances to rounding, across chunk boundaries.
"""

import numpy as np
import pytest

from insproc import kalman
from insproc.estimation.history import MemoryStore
from insproc.estimation.smoother import rts


def closed_loop_cv(N, dt, q, r, gap, rng, chunk):
    Phi = np.array([[1.0, dt], [0.0, 1.0]])
    Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    H = np.array([[1.0, 0.0]])
    x_true = np.zeros((N, 2))
    x_true[0] = [0.0, 1.0]
    Lq = np.linalg.cholesky(Q)
    for k in range(1, N):
        x_true[k] = Phi @ x_true[k - 1] + Lq @ rng.normal(size=2)
    y = x_true[:, 0] + rng.normal(size=N) * np.sqrt(r)
    x0, P0 = np.array([0.5, 0.5]), np.diag([1.0, 1.0])
    has = np.ones(N, bool)
    has[gap] = False
    store = MemoryStore()
    rows = {k: [] for k in ("time", "index", "nominal", "dx", "updated", "Phi", "P_prior", "P_post")}
    nominal = np.zeros((N, 2))
    x_nom, P = x0.copy(), P0.copy()
    for k in range(N):
        Phi_k = np.eye(2) if k == 0 else Phi
        if k > 0:
            x_nom = Phi @ x_nom
            P = Phi @ P @ Phi.T + Q
        P_prior = P.copy()
        dx = np.zeros(2)
        if has[k]:
            # error state: truth minus estimate; z = y - H x_nom = H dx + noise
            res = kalman.update(np.zeros(2), P, np.array([y[k] - x_nom[0]]), H, np.array([[r]]))
            dx, P = res.x, res.P
            x_nom = x_nom + dx
        nominal[k] = x_nom
        for name, v in (("time", k * dt), ("index", k), ("nominal", np.r_[x_nom, np.zeros(59)]),
                        ("dx", dx), ("updated", has[k]), ("Phi", Phi_k), ("P_prior", P_prior),
                        ("P_post", P)):
            rows[name].append(v)
        if len(rows["time"]) == chunk or k == N - 1:
            chunk = {name: np.array(v) for name, v in rows.items()}
            chunk["P_post"] = chunk["P_post"][chunk["updated"]]   # P(+) of updated epochs only
            store.append(chunk)
            rows = {name: [] for name in rows}
    return store, nominal, (Phi, Q, H, r, x0, P0, y, has)


def batch(N, Phi, Q, H, r, x0, P0, y, has):
    n = 2 * N
    A = np.zeros((n, n))
    b = np.zeros(n)
    P0i, Qi = np.linalg.inv(P0), np.linalg.inv(Q)
    A[:2, :2] += P0i
    b[:2] += P0i @ x0
    for k in range(1, N):
        i, j = slice(2 * k - 2, 2 * k), slice(2 * k, 2 * k + 2)
        # (x_k - Phi x_{k-1})^T Q^-1 (...)
        A[j, j] += Qi
        A[i, i] += Phi.T @ Qi @ Phi
        A[i, j] -= Phi.T @ Qi
        A[j, i] -= Qi @ Phi
    for k in range(N):
        if has[k]:
            j = slice(2 * k, 2 * k + 2)
            A[j, j] += H.T @ H / r
            b[j] += H[0] * y[k] / r
    cov = np.linalg.inv(A)
    return np.linalg.solve(A, b).reshape(N, 2), np.array([np.diag(cov[2*k:2*k+2, 2*k:2*k+2]) for k in range(N)])


@pytest.mark.parametrize("chunk", [7, 64, 1000])
def test_rts_equals_batch_least_squares(chunk):
    rng = np.random.default_rng(4)
    N = 150
    store, nominal, model = closed_loop_cv(N, 0.1, 0.2, 0.05, slice(60, 95), rng, chunk)
    ep = rts(store)
    smoothed = nominal + ep.delta        # truth-minus-estimate errors: truth = estimate + delta
    x_ls, var_ls = batch(N, *model)
    np.testing.assert_allclose(smoothed, x_ls, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ep.P_diag, var_ls, rtol=1e-8, atol=1e-14)
    # and the smoother did something: the forward estimate in the gap is far from it
    assert np.abs(nominal[60:95, 0] - x_ls[60:95, 0]).max() > 10 * np.abs(smoothed - x_ls).max() + 1e-3


def test_trajectory_take_and_concatenate_with_extras():
    from insproc.timeseries import Trajectory

    n = 10
    t = Trajectory(time=np.arange(n, dtype=float), L_b=np.zeros(n), lambda_b=np.zeros(n),
                   h_b=np.arange(n, dtype=float), v_eb_n=np.zeros((n, 3)),
                   C_b_n=np.tile(np.eye(3), (n, 1, 1)), extra={"a": np.arange(n, dtype=float)})
    part = t.take(slice(2, 5))
    assert np.array_equal(part.extra["a"], [2.0, 3.0, 4.0]) and len(part) == 3
    mask = t.take(np.arange(n) % 3 == 0)
    assert np.array_equal(mask.extra["a"], [0.0, 3.0, 6.0, 9.0])
    back = Trajectory.concatenate([t.take(slice(0, 4)), t.take(slice(4, None))])
    assert np.array_equal(back.h_b, t.h_b) and np.array_equal(back.extra["a"], t.extra["a"])


def _reference_recursion(Phi, P_prior, P_post_full, dx):
    """The closed-loop RTS recursion written out with numpy, last epoch first."""
    m, n = dx.shape
    ds, Ps = np.zeros((m, n)), np.zeros((m, n, n))
    Ps[-1] = P_post_full[-1]
    for r in range(m - 2, -1, -1):
        A = P_post_full[r] @ Phi[r + 1].T @ np.linalg.inv(P_prior[r + 1])
        ds[r] = A @ (ds[r + 1] + dx[r + 1])
        Ps[r] = P_post_full[r] + A @ (Ps[r + 1] - P_prior[r + 1]) @ A.T
    return ds, Ps


def _random_spd(rng, n, scales):
    G = rng.normal(size=(n, n))
    return np.diag(scales) @ (G @ G.T + n * np.eye(n)) @ np.diag(scales)


@pytest.mark.parametrize("indefinite", [False, True])
def test_backward_kernel_matches_the_written_out_recursion(indefinite):
    """Cholesky path and its LU fallback (a P(-) that rounding left indefinite)."""
    from insproc.estimation.smoother import rts_backward_chunk

    rng = np.random.default_rng(11)
    m, n = 6, 7
    scales = 10.0 ** rng.uniform(-7, 1, n)          # states of very different magnitudes
    # well conditioned in units of each state's size, sparse rows (as the INS model's)
    Phi = np.array([np.eye(n) + np.diag(scales) @ np.triu(rng.normal(0, 0.1, (n, n))
                    * (rng.random((n, n)) < 0.4)) @ np.diag(1.0 / scales) for _ in range(m)])
    P_post = np.array([_random_spd(rng, n, scales) for _ in range(m)])
    updated = np.array([True, False, True, True, False, True])
    P_prior = np.array([Phi[r] @ P_post[r - 1] @ Phi[r].T + 0.1 * _random_spd(rng, n, scales)
                        if r else P_post[0] for r in range(m)])
    P_post[~updated] = P_prior[~updated]
    if indefinite:
        # an a-priori covariance with a (tiny) negative eigenvalue: not positive definite
        w, V = np.linalg.eigh(P_prior[3])
        w[0] = -1e-3 * abs(w[0])
        P_prior[3] = (V * w) @ V.T
    dx = rng.normal(size=(m, n)) * scales * updated[:, None]
    ref_ds, ref_Ps = _reference_recursion(Phi, P_prior, P_post, dx)
    out_ds, out_diag, out_att = np.zeros((m, n)), np.zeros((m, n)), np.zeros((m, 3, 3))
    carry = [np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)]
    rts_backward_chunk(Phi, P_prior, np.ascontiguousarray(P_post[updated]), updated, dx, False,
                       *carry, out_ds, out_diag, out_att)
    np.testing.assert_allclose(out_ds, ref_ds, rtol=1e-8, atol=1e-12 * scales.max())
    np.testing.assert_allclose(out_diag, np.einsum("kii->ki", ref_Ps), rtol=1e-8)
    np.testing.assert_allclose(out_att, ref_Ps[:, :3, :3], rtol=1e-8, atol=1e-10 * scales[:3].max() ** 2)


def test_interp_columns_equals_numpy_interp():
    from insproc.estimation.smoother import interp_columns

    rng = np.random.default_rng(3)
    te = np.cumsum(rng.uniform(0.05, 0.2, 40))
    values = rng.normal(size=(40, 4))
    t = np.sort(np.r_[rng.uniform(te[0] - 1, te[-1] + 1, 500), te])
    out = np.empty((t.size, 4))
    interp_columns(t, te, values, out)
    ref = np.column_stack([np.interp(t, te, values[:, i]) for i in range(4)])
    np.testing.assert_array_equal(out, ref)
