"""Rauch-Tung-Striebel backward pass over a stored closed-loop forward run.

Groves book sec. 3.4.2 (eqs. 3.77-3.78); tutorial sec. VII.  The RTS smoother combines the
forward filter's estimate at epoch k with everything after it::

    A_k     = P_k(+) Phi_{k+1}^T P_{k+1}(-)^-1
    x_k(s)  = x_k(+) + A_k (x_{k+1}(s) - x_{k+1}(-))
    P_k(s)  = P_k(+) + A_k (P_{k+1}(s) - P_{k+1}(-)) A_k^T

Closed loop (this filter feeds every estimate back and resets the error state): take the
error state at epoch k relative to the forward solution *after* that epoch's feedback.  Then
the forward a-posteriori state is zero, the a-priori state at k + 1 (relative to the
solution predicted from the corrected one) is zero too, and the smoothed error relative to
the predicted solution at k + 1 is the smoothed error relative to the corrected one plus
the correction that was applied there, ``x_{k+1}(s) + dx_{k+1}``.  So::

    delta_k(s) = A_k (delta_{k+1}(s) + dx_{k+1}),    delta_{N-1}(s) = 0

with the same A_k and covariance recursion; exact for the linearised filter whatever the
epoch had (GNSS, ZUPT, NHC, nothing in an outage).  The smoothed solution is the forward
solution corrected by ``delta(s)`` with the closed-loop correction of eqs. 91-93.

Between filter epochs the strapdown is re-run from the stored solution with the stored IMU
compensation (which reproduces the forward solution sample for sample) and corrected by the
smoothed error interpolated linearly in time between ``delta_k(s)`` (interval start) and
``delta_{k+1}(s) + dx_{k+1}`` (interval end, relative to the uncorrected prediction): the
first-order conditional mean of the error inside the interval, which keeps the IMU-rate
dynamics of the solution (no interpolation of positions).

The matrices are read from the store a chunk at a time, last chunk first, so memory depends
on the chunk size, not on the length of the log.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from insproc import earth
from insproc.attitude import rotvec_to_dcm
from insproc.estimation.history import NOMINAL
from insproc.estimation.states import CROSS_COUPLING_INDEX, StateLayout
from insproc.nav.mechanization import ned_kernel
from insproc.timeseries import Trajectory

__all__ = ["SmoothedEpochs", "rts_backward_chunk", "rts", "smoothed_nominal", "render",
           "epochs_table", "constant_states",
           "trajectory_between", "epoch_sigmas", "RenderedTrajectory", "interp_columns"]


@numba.njit(cache=True)
def rts_backward_chunk(Phi, P_prior, P_post, updated, dx, has_next, c_ds, c_Ps, c_Phi, c_Pprior,
                       c_dx, out_ds, out_Ps_diag, out_Ps_att):
    """Backward RTS recursion over one chunk of epochs, last row first (closed-loop form).

    Parameters
    ----------
    Phi, P_prior : (m, n, n) float64
        Transition matrix from the previous epoch, a-priori covariance.
    P_post : (u, n, n) float64
        A-posteriori covariance of the ``u`` updated epochs, in order (elsewhere P(+) = P(-)).
    updated : (m,) bool
        Which epochs had a measurement update.
    dx : (m, n) float64
        Correction fed back at each epoch (zero where there was no update).
    has_next : bool
        False for the last chunk of the run (its last row starts the recursion).
    c_ds, c_Ps, c_Phi, c_Pprior, c_dx : carry from the epoch after this chunk (in/out):
        smoothed error, smoothed covariance, and that epoch's Phi, P(-) and dx.
    out_ds : (m, n); out_Ps_diag : (m, n); out_Ps_att : (m, k, k)
        Smoothed error (relative to the corrected forward solution), diagonal of the smoothed
        covariance and its leading k x k block (k = 3: attitude; 9: attitude, velocity and
        position).

    Returns
    -------
    bool
        True (the carry is set for the chunk before).

    Notes
    -----
    ``A^T = P(-)^-1 Phi P(+)`` is solved by Cholesky factors of P(-) scaled to unit diagonal
    first (the position states in radians and the bias states differ by twelve orders of
    magnitude), with an LU solve as the fallback should rounding leave the scaled matrix
    not positive definite.  ``Phi P(+)`` uses the non-zeros of each row of Phi only (the
    bias, scale-factor and other sensor-error rows are diagonal).
    """
    m, n = dx.shape
    d = np.empty(n); ds = np.empty(n); sc = np.empty(n); isc = np.empty(n)
    L = np.empty((n, n)); Z = np.empty((n, n)); At = np.empty((n, n)); A = np.empty((n, n))
    D = np.empty((n, n)); AD = np.empty((n, n)); Ps = np.empty((n, n)); B = np.empty((n, n))
    nzc = np.empty((n, n), dtype=np.int64); nzn = np.empty(n, dtype=np.int64)
    p = P_post.shape[0]
    for r in range(m - 1, -1, -1):
        if updated[r]:
            p -= 1
            Pp = P_post[p]
        else:
            Pp = P_prior[r]
        if has_next:
            for i in range(n):
                d[i] = c_ds[i] + c_dx[i]
                sc[i] = np.sqrt(c_Pprior[i, i])
                isc[i] = 1.0 / sc[i]
            # Cholesky of the unit-diagonal scaled P(-): L L^T
            ok = True
            for j in range(n):
                s = 1.0
                for k in range(j):
                    s -= L[j, k] * L[j, k]
                if s <= 0.0:
                    ok = False
                    break
                ljj = np.sqrt(s)
                L[j, j] = ljj
                il = 1.0 / ljj
                for i in range(j + 1, n):
                    v = c_Pprior[i, j] * isc[i] * isc[j]
                    for k in range(j):
                        v -= L[i, k] * L[j, k]
                    L[i, j] = v * il
            # B = Phi Pp using the nonzeros of Phi's rows
            for i in range(n):
                c = 0
                for j in range(n):
                    if c_Phi[i, j] != 0.0:
                        nzc[i, c] = j
                        c += 1
                nzn[i] = c
            for i in range(n):
                for j in range(n):
                    B[i, j] = 0.0
                for q in range(nzn[i]):
                    k = nzc[i, q]
                    f = c_Phi[i, k]
                    for j in range(n):
                        B[i, j] += f * Pp[k, j]
            if ok:
                # forward substitution L Z = diag(isc) B
                for i in range(n):
                    for j in range(n):
                        Z[i, j] = B[i, j] * isc[i]
                    for k in range(i):
                        lik = L[i, k]
                        for j in range(n):
                            Z[i, j] -= lik * Z[k, j]
                    il = 1.0 / L[i, i]
                    for j in range(n):
                        Z[i, j] *= il
                # back substitution L^T Y = Z (Y in Z)
                for i in range(n - 1, -1, -1):
                    for k in range(i + 1, n):
                        lki = L[k, i]
                        for j in range(n):
                            Z[i, j] -= lki * Z[k, j]
                    il = 1.0 / L[i, i]
                    for j in range(n):
                        Z[i, j] *= il
            else:
                for i in range(n):
                    for j in range(n):
                        L[i, j] = c_Pprior[i, j] * isc[i] * isc[j]
                        B[i, j] *= isc[i]
                Z[:, :] = np.linalg.solve(L, B)
            for i in range(n):
                for j in range(n):
                    v = Z[i, j] * isc[i]
                    At[i, j] = v
                    A[j, i] = v
                    D[i, j] = c_Ps[i, j] - c_Pprior[i, j]
            np.dot(A, d, ds)
            np.dot(A, D, AD)
            np.dot(AD, At, Ps)
            for i in range(n):
                for j in range(i, n):
                    v = Pp[i, j] + 0.5 * (Ps[i, j] + Ps[j, i])
                    Ps[i, j] = v
                    Ps[j, i] = v
        else:
            for i in range(n):
                ds[i] = 0.0
                for j in range(n):
                    Ps[i, j] = Pp[i, j]
            has_next = True
        for i in range(n):
            out_ds[r, i] = ds[i]
            out_Ps_diag[r, i] = Ps[i, i]
            c_ds[i] = ds[i]
            c_dx[i] = dx[r, i]
            for j in range(n):
                c_Ps[i, j] = Ps[i, j]
                c_Phi[i, j] = Phi[r, i, j]
                c_Pprior[i, j] = P_prior[r, i, j]
        for i in range(out_Ps_att.shape[1]):
            for j in range(out_Ps_att.shape[2]):
                out_Ps_att[r, i, j] = Ps[i, j]
    return has_next


@dataclass
class SmoothedEpochs:
    """The backward pass's result per filter epoch.

    time, index : (N,) epoch time [s] and IMU sample index
    nominal : (N, 61) forward solution after each epoch's feedback (estimation.history)
    dx : (N, n) forward corrections; delta : (N, n) smoothed errors relative to ``nominal``
    P_diag : (N, n) smoothed covariance diagonal; P_att : (N, 3, 3) its attitude block
    P_pos : (N, 3, 3) its position block (curvilinear errors: rad, rad, m)
    """

    time: np.ndarray
    index: np.ndarray
    nominal: np.ndarray
    dx: np.ndarray
    delta: np.ndarray
    P_diag: np.ndarray
    P_att: np.ndarray
    P_pos: np.ndarray | None = None


def rts(store, on_progress=None) -> SmoothedEpochs:
    """Run the backward pass over a store filled by ``run_forward(..., store=store)``."""
    light = store.light()
    N, n = light["dx"].shape
    delta = np.empty((N, n))
    P_diag = np.empty((N, n))
    P_att = np.empty((N, 3, 3))
    P_pos = np.empty((N, 3, 3))
    c_ds, c_dx = np.zeros(n), np.zeros(n)
    c_Ps, c_Phi, c_Pprior = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    has_next = False
    hi = N
    for chunk in store.reversed_chunks():
        m = chunk["Phi"].shape[0]
        lo = hi - m
        upd = np.ascontiguousarray(light["updated"][lo:hi], dtype=np.bool_)
        if chunk["P_post"].shape[0] != np.count_nonzero(upd):
            raise ValueError("a chunk's P_post rows do not match its updated epochs")
        nav = np.empty((m, 9, 9))       # attitude, velocity, position block of P(s)
        has_next = rts_backward_chunk(
            np.ascontiguousarray(chunk["Phi"]), np.ascontiguousarray(chunk["P_prior"]),
            np.ascontiguousarray(chunk["P_post"]), upd, np.ascontiguousarray(light["dx"][lo:hi]),
            has_next, c_ds, c_Ps, c_Phi, c_Pprior, c_dx, delta[lo:hi], P_diag[lo:hi], nav)
        P_att[lo:hi] = nav[:, :3, :3]
        P_pos[lo:hi] = nav[:, 6:9, 6:9]
        hi = lo
        if on_progress is not None:
            on_progress(N - lo, N)
    if hi != 0:
        raise ValueError(f"the store's chunks hold {N - hi} epochs, its light arrays {N}")
    return SmoothedEpochs(time=light["time"], index=light["index"].astype(np.int64),
                          nominal=light["nominal"], dx=light["dx"], delta=delta, P_diag=P_diag,
                          P_att=P_att, P_pos=P_pos)


def smoothed_nominal(nominal: np.ndarray, delta: np.ndarray, layout: StateLayout) -> np.ndarray:
    """The nominal vectors corrected by errors ``delta`` (closed-loop correction, eqs. 91-93).

    Navigation states, lever arm, mounting, sideslip and odometer scale factor are
    estimate-minus-truth errors
    (subtracted); bias, scale-factor, cross-coupling and g-sensitivity states are residuals
    (added to the compensation), as in the forward filter's feedback.
    """
    out = np.array(nominal, dtype=float, copy=True)
    sl = layout.slices
    N = out.shape[0]
    out[:, NOMINAL["pos"]] -= delta[:, sl["pos"]]
    out[:, NOMINAL["vel"]] -= delta[:, sl["vel"]]
    C = out[:, NOMINAL["C_b_n"]].reshape(N, 3, 3)
    out[:, NOMINAL["C_b_n"]] = (rotvec_to_dcm(-delta[:, sl["att"]]) @ C).reshape(N, 9)
    out[:, NOMINAL["b_a"]] += delta[:, sl["b_a"]]
    out[:, NOMINAL["b_g"]] += delta[:, sl["b_g"]]
    for key, s_name, m_name in (("M_a", "s_a", "m_a"), ("M_g", "s_g", "m_g")):
        M = out[:, NOMINAL[key]].reshape(N, 3, 3)
        if s_name in layout:
            for i in range(3):
                M[:, i, i] += delta[:, sl[s_name].start + i]
        if m_name in layout:
            for k, (i, j) in enumerate(CROSS_COUPLING_INDEX):
                M[:, i, j] += delta[:, sl[m_name].start + k]
        out[:, NOMINAL[key]] = M.reshape(N, 9)
    if "G_g" in layout:
        out[:, NOMINAL["G_g"]] += delta[:, sl["G_g"]]
    if "l_ba_b" in layout:
        out[:, NOMINAL["l_ba_b"]] -= delta[:, sl["l_ba_b"]]
    if "mount" in layout:
        Cv = out[:, NOMINAL["C_b_v"]].reshape(N, 3, 3)
        out[:, NOMINAL["C_b_v"]] = (rotvec_to_dcm(-delta[:, sl["mount"]]) @ Cv).reshape(N, 9)
    if "slip" in layout:
        out[:, NOMINAL["slip"]] -= delta[:, sl["slip"]]
    if "odo_k" in layout:
        out[:, NOMINAL["odo_k"]] -= delta[:, sl["odo_k"]]
    return out


@numba.njit(cache=True)
def _correct(pos, vel, C, e):
    """Remove the errors e = (att, vel, pos) from one solution, in place (eqs. 91-93).

    ``C <- rotvec_to_dcm(-e_att) C`` by Rodrigues' formula, without temporaries.
    """
    for i in range(3):
        vel[i] -= e[3 + i]
        pos[i] -= e[6 + i]
    x, y, z = e[0], e[1], e[2]
    a2 = x * x + y * y + z * z
    if a2 == 0.0:
        return
    if a2 < 1e-8:
        k1 = 1.0 - a2 / 6.0
        k2 = 0.5 - a2 / 24.0
    else:
        a = np.sqrt(a2)
        k1 = np.sin(a) / a
        k2 = (1.0 - np.cos(a)) / a2
    # R = I - k1 [e x] + k2 [e x]^2,  [e x]^2 = e e^T - a2 I
    r00 = 1.0 + k2 * (x * x - a2)
    r11 = 1.0 + k2 * (y * y - a2)
    r22 = 1.0 + k2 * (z * z - a2)
    r01 = k1 * z + k2 * x * y
    r10 = -k1 * z + k2 * x * y
    r02 = -k1 * y + k2 * x * z
    r20 = k1 * y + k2 * x * z
    r12 = k1 * x + k2 * y * z
    r21 = -k1 * x + k2 * y * z
    for j in range(3):
        c0, c1, c2 = C[0, j], C[1, j], C[2, j]
        C[0, j] = r00 * c0 + r01 * c1 + r02 * c2
        C[1, j] = r10 * c0 + r11 * c1 + r12 * c2
        C[2, j] = r20 * c0 + r21 * c1 + r22 * c2


@numba.njit(cache=True)
def render(r0, r1, t, dt, alpha, upsilon, index, nominal, err_start, err_end, hold,
           out_pos, out_vel, out_C):
    """The IMU-rate solution over epochs r0..r1, re-integrated and corrected.

    Sample ``j`` of the record goes to row ``j - index[r0]`` of the out arrays, which hold
    ``index[r1] - index[r0] + 1`` rows.  Each interval (index[r], index[r+1]] is integrated
    from ``nominal[r]`` with its compensation (b_a, b_g, M_a, M_g, G_g), the samples inside
    corrected by ``(1 - u) err_start[r] + u err_end[r + 1]`` (u: fraction of the interval),
    the epoch samples by ``err_start``.  err_* hold (att, vel, pos) errors, (N, 9).
    """
    base = index[r0]
    pos = np.empty(3)
    vel = np.empty(3)
    C = np.empty((3, 3))
    b_a = np.empty(3)
    b_g = np.empty(3)
    M_a = np.empty((3, 3))
    M_g = np.empty((3, 3))
    G_g = np.empty((3, 3))
    e = np.empty(9)
    for r in range(r0, r1 + 1):
        nom = nominal[r]
        for i in range(3):
            pos[i] = nom[i]
            vel[i] = nom[3 + i]
            b_a[i] = nom[15 + i]
            b_g[i] = nom[18 + i]
            for j in range(3):
                C[i, j] = nom[6 + 3 * i + j]
                M_a[i, j] = nom[21 + 3 * i + j]
                M_g[i, j] = nom[30 + 3 * i + j]
                G_g[i, j] = nom[39 + 3 * i + j]
        q = index[r] - base
        out_pos[q] = pos
        out_vel[q] = vel
        out_C[q] = C
        _correct(out_pos[q], out_vel[q], out_C[q], err_start[r])
        if r == r1:
            break
        s = index[r]
        f = index[r + 1]
        ned_kernel(dt[s:f], alpha[s:f], upsilon[s:f], pos, vel, C,
                   out_pos[s + 1 - base:f + 1 - base], out_vel[s + 1 - base:f + 1 - base],
                   out_C[s + 1 - base:f + 1 - base], hold, s, b_a, b_g, M_a, M_g, G_g)
        span = t[f] - t[s]
        for j in range(s + 1, f):
            u = (t[j] - t[s]) / span
            for i in range(9):
                e[i] = (1.0 - u) * err_start[r, i] + u * err_end[r + 1, i]
            _correct(out_pos[j - base], out_vel[j - base], out_C[j - base], e)


def epoch_sigmas(P_diag: np.ndarray, P_att: np.ndarray, nominal: np.ndarray,
                 layout: StateLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1-sigma NED position [m], velocity [m/s] and roll/pitch/yaw [rad] per epoch."""
    from insproc.estimation.forward import euler_sigma

    L = nominal[:, 0]
    h = nominal[:, 2]
    R_N, R_E = earth.radii_of_curvature(L)
    sd_pos = np.sqrt(np.maximum(P_diag[:, layout.slices["pos"]], 0.0))
    sig_r = sd_pos * np.column_stack([R_N + h, (R_E + h) * np.cos(L), np.ones(L.size)])
    sig_v = np.sqrt(np.maximum(P_diag[:, layout.slices["vel"]], 0.0))
    C = nominal[:, NOMINAL["C_b_n"]].reshape(-1, 3, 3)
    return sig_r, sig_v, euler_sigma(P_att, C)


@numba.njit(cache=True)
def interp_columns(t, te, values, out):
    """Linear interpolation of every column of ``values`` (at sorted times ``te``) to the
    sorted times ``t``, into ``out`` (len(t), k); constant outside ``te``; the same numbers
    as np.interp column by column, in one pass."""
    N = te.size
    r = 0
    for j in range(t.size):
        tj = t[j]
        while r < N - 2 and te[r + 1] <= tj:
            r += 1
        if N == 1 or tj <= te[0]:
            out[j, :] = values[0]
            continue
        if tj >= te[N - 1]:
            out[j, :] = values[N - 1]
            continue
        dt = tj - te[r]
        span = te[r + 1] - te[r]
        for i in range(values.shape[1]):   # np.interp's arithmetic, for identical results
            out[j, i] = (values[r + 1, i] - values[r, i]) / span * dt + values[r, i]


class _Prepared:
    """Per-epoch arrays the IMU-rate trajectory is made from, computed once per run.

    err_start, err_end : (N, 9) errors removed at an interval's start and end (smoothed:
    delta and delta + dx; forward: zero); nominal : (N, 61) contiguous; columns : (N, 15)
    sigma_r_n, sigma_v_n, sigma_euler, b_a, b_g at the epochs (interpolated to the samples).
    """

    def __init__(self, epochs: SmoothedEpochs, layout: StateLayout, smoothed: bool,
                 sigmas: tuple | None) -> None:
        core = slice(0, 9)
        if smoothed:
            self.err_start = np.ascontiguousarray(epochs.delta[:, core])
            self.err_end = np.ascontiguousarray(epochs.delta[:, core] + epochs.dx[:, core])
        else:
            self.err_start = np.zeros((epochs.index.size, 9))
            self.err_end = self.err_start
        self.nominal = np.ascontiguousarray(epochs.nominal)
        nom = smoothed_nominal(epochs.nominal, epochs.delta if smoothed
                               else np.zeros_like(epochs.delta), layout)
        if sigmas is None:
            sig = epoch_sigmas(epochs.P_diag, epochs.P_att, nom, layout)
        else:
            sig = tuple(np.asarray(a) for a in sigmas)
        self.columns = np.ascontiguousarray(np.column_stack(
            sig + (nom[:, NOMINAL["b_a"]], nom[:, NOMINAL["b_g"]])), dtype=float)


def trajectory_between(r0: int, r1: int, imu_time: np.ndarray, inc, epochs: SmoothedEpochs,
                       layout: StateLayout, *, hold_height: bool, smoothed: bool = True,
                       sigmas: tuple | None = None, skip_first: bool = False,
                       prepared: _Prepared | None = None) -> Trajectory:
    """The IMU-rate trajectory over epochs r0..r1 (samples index[r0]..index[r1]).

    With ``smoothed`` the RTS solution with smoothed sigmas and biases; otherwise the forward
    solution re-run from the store, with the per-epoch NED position, velocity and Euler
    sigmas ``sigmas`` (the forward filter's; default: those of ``epochs.P_diag``).
    ``skip_first`` leaves out sample index[r0] (the last sample of the previous piece);
    ``prepared`` carries the per-epoch arrays between calls (made here when None).
    """
    pre = _Prepared(epochs, layout, smoothed, sigmas) if prepared is None else prepared
    idx = epochs.index
    m = int(idx[r1] - idx[r0] + 1)
    o_pos, o_vel, o_C = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3, 3))
    render(r0, r1, imu_time, inc.dt, inc.alpha_ib_b, inc.upsilon_ib_b, idx, pre.nominal,
           pre.err_start, pre.err_end, hold_height, o_pos, o_vel, o_C)
    k = 1 if skip_first else 0
    t = imu_time[idx[r0] + k: idx[r1] + 1]
    cols = np.empty((t.size, pre.columns.shape[1]))
    interp_columns(t, epochs.time[r0:r1 + 1], pre.columns[r0:r1 + 1], cols)
    extra = {f"accel_bias_{a}": cols[:, 9 + i] for i, a in enumerate("xyz")}
    extra.update({f"gyro_bias_{a}": cols[:, 12 + i] for i, a in enumerate("xyz")})
    return Trajectory(time=t, L_b=o_pos[k:, 0], lambda_b=o_pos[k:, 1], h_b=o_pos[k:, 2],
                      v_eb_n=o_vel[k:], C_b_n=o_C[k:], sigma_r_n=cols[:, 0:3],
                      sigma_v_n=cols[:, 3:6], sigma_euler=cols[:, 6:9], extra=extra)


class RenderedTrajectory:
    """An IMU-rate trajectory made on demand from smoothed (or forward) epochs, in chunks.

    Nothing per IMU epoch is held: :meth:`chunks` re-runs the strapdown a chunk of about
    ``chunk_samples`` samples at a time, so a writer can stream a log of any length;
    :meth:`thin` keeps every k-th sample (for plots).  ``every`` decimates the output
    (every-th IMU sample, counted from the first).
    """

    def __init__(self, imu_time, inc, epochs: SmoothedEpochs, layout: StateLayout, *,
                 hold_height: bool, smoothed: bool = True, sigmas: tuple | None = None,
                 every: int = 1, chunk_samples: int = 2**17) -> None:
        self.imu_time, self.inc, self.epochs, self.layout = imu_time, inc, epochs, layout
        self.hold_height, self.smoothed, self.sigmas = hold_height, smoothed, sigmas
        self.every, self.chunk_samples = int(every), int(chunk_samples)
        self.time = imu_time[::self.every]
        self._prepared: _Prepared | None = None

    def __len__(self) -> int:
        return int(self.time.size)

    def chunks(self, every: int | None = None):
        """Trajectory pieces in time order (each sample once), decimated by ``every``."""
        step = self.every if every is None else int(every)
        if self._prepared is None:
            self._prepared = _Prepared(self.epochs, self.layout, self.smoothed, self.sigmas)
        idx = self.epochs.index
        N = idx.size
        r0 = 0
        first = True
        while r0 < N - 1:
            r1 = int(np.searchsorted(idx, idx[r0] + self.chunk_samples, side="right")) - 1
            r1 = min(max(r1, r0 + 1), N - 1)
            tr = trajectory_between(r0, r1, self.imu_time, self.inc, self.epochs, self.layout,
                                    hold_height=self.hold_height, smoothed=self.smoothed,
                                    skip_first=step == 1 and not first, prepared=self._prepared)
            if step == 1:
                yield tr
            else:
                j = np.arange(idx[r0], idx[r1] + 1)
                yield tr.take((j % step == 0) & (first | (j > idx[r0])))
            first = False
            r0 = r1

    def thin(self, every: int) -> Trajectory:
        """The whole trajectory at every ``every``-th IMU sample, in memory."""
        parts = list(self.chunks(every))
        return Trajectory.concatenate(parts)


def epochs_table(ep: SmoothedEpochs, layout: StateLayout) -> dict:
    """Smoothed states at the filter epochs, with the keys of ForwardResult.epochs (and
    ``P_r_n``: the smoothed NED position covariance [m^2], when the epochs have P_pos)."""
    nom = smoothed_nominal(ep.nominal, ep.delta, layout)
    sig = np.sqrt(np.maximum(ep.P_diag, 0.0))
    # copies of the columns: views would keep the whole (n, 62) nominal array and the
    # (n, states) sigmas alive with the table
    out = {"time": ep.time, "index": ep.index, "b_a": nom[:, NOMINAL["b_a"]].copy(),
           "b_g": nom[:, NOMINAL["b_g"]].copy(), "sigma_b_a": sig[:, layout.slices["b_a"]].copy(),
           "sigma_b_g": sig[:, layout.slices["b_g"]].copy(), "P_diag": ep.P_diag,
           "labels": layout.labels}
    if ep.P_pos is not None:
        L, h = nom[:, 0], nom[:, 2]
        R_N, R_E = earth.radii_of_curvature(L)
        s = np.column_stack([R_N + h, (R_E + h) * np.cos(L), -np.ones(L.size)])
        out["P_r_n"] = ep.P_pos * s[:, :, None] * s[:, None, :]
    return out


def constant_states(ep: SmoothedEpochs, layout: StateLayout) -> dict:
    """Smoothed estimates of the optional constant states (from the first epoch), for reports."""
    from insproc.attitude import dcm_to_euler

    nom = smoothed_nominal(ep.nominal[:1], ep.delta[:1], layout)[0]
    out = {}
    if "l_ba_b" in layout:
        out["lever_arm_m"] = [float(v) for v in nom[NOMINAL["l_ba_b"]]]
    if "mount" in layout:
        out["mounting_deg"] = [float(v) for v in
                               np.degrees(dcm_to_euler(nom[NOMINAL["C_b_v"]].reshape(3, 3)))]
    if "slip" in layout:
        out["sideslip_rad_per_m_s2"] = float(nom[NOMINAL["slip"]][0])
    if "odo_k" in layout:
        out["odometer_scale_factor"] = float(nom[NOMINAL["odo_k"]][0])
    return out
