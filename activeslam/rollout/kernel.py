"""Compiled belief rollout for the EKF, the Joseph EKF and the local-sigma-point UKF (numba).

:func:`activeslam.rollout.simulate.simulate` on its reference path runs K rollouts step by step over
the whole batch: every step touches all K covariances (``K n^2`` doubles, far more than a core's
cache at K = 200), so the batched numpy path streams the covariances through memory several times
per step and pays Python overhead per sighting. This kernel turns the loops around: each thread
takes one sample and runs it through a block of time steps, so that sample's ``n x n`` covariance
(15 kB at n = 43) stays in the L1/L2 cache for the whole block, and the samples are spread over the
cores with ``prange``.

**One model.** The kernel writes no equation of the paper itself: the motion, its Jacobian, the
noise gain and ``Q``, the relative-position measurement, its Jacobian and the sensing test are
the functions of :mod:`activeslam.model.equations`, compiled by :func:`compile_equations`
(``numba.njit(inline="always")``, with ``numpy`` as their ops namespace) and inlined into the
loops below. What the kernel adds is the fused arithmetic of the filters on one sample.

**Only the upper triangle is updated.** The covariance is exactly symmetric on the reference
path (every correction there is computed from commuting products), so an entry ``(j, i)`` would
be computed from the same operands as ``(i, j)`` and is not computed at all here: inside a block
of steps the kernel keeps only ``P[i, j], j >= i`` current and mirrors it into the lower triangle
once, at the end of the block. That halves the ``O(n^2)`` work of every sighting, the only
``O(n^2)`` term of a step. A row ``c`` of ``P`` that a sighting needs is read as
``P[min(c, i), max(c, i)]``.

The arithmetic is the structured path of :mod:`activeslam.estimators.ekf` (and the local path of
:mod:`activeslam.estimators.ukf`), operation for operation in the same order, so the kernel
reproduces the numpy reference to round-off (``tests/test_kernel.py`` checks 1e-12 on every
scenario):

* EKF predict, eq. (11): ``Phi P Phi^T + Q``. ``Phi`` is the identity but for the ``x_r, y_r``
  rows' heading entries ``(a_r, b_r)`` of :func:`~activeslam.model.equations.motion_jacobian`:
  on the robot-landmark block (upper triangle: robot rows, landmark columns) it is a row update
  ``P[x_r, l] += a_r P[phi_r, l]``; the small ``3R x 3R`` robot block is copied out, updated by
  rows, then columns, ``Q_r`` of :func:`~activeslam.model.equations.process_noise` added
  (``var_r`` = :attr:`~activeslam.model.system.System.wheel_increment_var`), symmetrised as the
  reference does, and written back. The landmark block is unchanged.
* EKF update per visible sighting, in ``system.pairs`` order, ``H`` at the current mean (eq.
  12/28): ``U^T = H P`` from the five touched rows, ``S = H U + R_j``; standard form
  ``P - V V^T`` with ``V^T = L^-1 U^T`` (closed-form 2x2 Cholesky of ``S``; the gain form
  ``P - (K U^T + U K^T)/2`` if ``S`` is not positive definite); Joseph form
  ``P + K Z^T + Z K^T`` with ``Z = K S / 2 - U``.
* UKF (:class:`activeslam.estimators.ukf.UKF` with ``local=True``): predict on the sigma points of
  the ``3R``-dimensional robot marginal, the robot-landmark block by the statistical
  linearisation ``A = Wc_1 c D^T L^-1`` (the derivation is in :mod:`activeslam.estimators.ukf`);
  update per sighting on the 11 sigma points of the five touched states, which gives an
  effective ``H~`` (``2 x 5``) and the sigma-point ``S``, then exactly the EKF's rank-2
  ``P - V V^T`` correction. So the UKF costs an EKF's ``O(n^2)`` per sighting plus ``O(1)``
  sigma-point work.

The noise is not drawn here: the caller passes the standard-normal draws of a block of steps in
the reference's order (per step: wheel increments ``(K, R, 2)``, then measurement noise
``(K, J, 2)``), so the noisy results match the numpy path too. In the noise-free mode the EKFs'
truth and estimate coincide (the maximum-likelihood measurements give zero residuals), so only
the covariance is propagated and the mean is the noise-free trajectory; the UKF's sigma-point
mean departs from ``f(m)``, so it tracks the (noise-free) truth separately.

**Two kernels, compiled when first used.** :func:`kernel` builds one kernel for the EKFs and one
for the UKF (the filter family is a compile-time constant, so each compiles only its own
branches); a run compiles only the one its estimator needs. Each is compiled with
``cache=True``: the machine code is stored in numba's cache (``__pycache__`` next to this module,
or under ``NUMBA_CACHE_DIR``) and loaded on later runs; the cache key includes the source of the
equations the kernel inlines (:class:`ModelCache`), so a change of the model recompiles it.
Before it compiles, the first run says so on stderr (:func:`announce_compile`). Every argument
has one fixed type, so there is one signature per kernel. ``fastmath`` is off: the 1e-12
agreement with the reference is the contract, and reassociation would reorder the sums the
reference evaluates left to right (exact symmetry does not need it either: only one triangle is
computed). What made the ``O(n^2)`` loops fast is their form: each runs over a slice from index
0 (``row = P[i, i:]``, ``range(n - i)``), so numba knows the index is non-negative, drops its
negative-index wraparound and LLVM vectorises the loop; written as ``range(i, n)`` on the full
row it stayed scalar.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import types
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np
from numba import njit, prange
from numba.core.caching import FunctionCache

from activeslam.core.types import Belief
from activeslam.model import equations as model
from activeslam.rollout.batch import Recording, RolloutBatch

if TYPE_CHECKING:
    from activeslam.estimators.base import Estimator
    from activeslam.model.scenario import Obstacle
    from activeslam.model.system import System

#: estimator codes of the kernel (``mode``)
EKF_MODE, JOSEPH_MODE, UKF_MODE = 0, 1, 2
_TWO_PI = 2.0 * np.pi


# ------------------------------------------------------------------------- the model, compiled
def compile_equations(equations: types.ModuleType = model, jit: bool = True) -> types.ModuleType:
    """A module holding every function of ``equations``, compiled with
    ``numba.njit(inline="always")`` (``jit=False``: the plain functions), whose calls to each
    other go to the compiled forms. Compilation is lazy: only what a kernel calls compiles.

    Its ``fingerprint`` is a hash of the functions' source, for the kernel's cache key.
    """
    namespace = dict(vars(equations))  # the functions' globals: their names rebound below
    out = types.ModuleType(f"{equations.__name__}[compiled]")
    digest = hashlib.sha256()
    for name, fn in vars(equations).items():
        if not isinstance(fn, types.FunctionType):
            continue
        digest.update(name.encode() + inspect.getsource(fn).encode())
        rebound = types.FunctionType(
            fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__
        )
        namespace[name] = njit(inline="always")(rebound) if jit else rebound
        setattr(out, name, namespace[name])
    out.fingerprint = digest.hexdigest()  # type: ignore[attr-defined]
    return out


#: the equations as the kernels call them
eq = compile_equations()


@njit(cache=True, inline="always")
def _wrap(a):
    """``activeslam.core.linalg.wrap_angle``: to ``[-pi, pi)`` (floor modulo, as numpy's ``%``)."""
    return (a + np.pi) % _TWO_PI - np.pi


@njit(cache=True)
def _cholesky(A, L, d):
    """Lower Cholesky factor of ``A[:d, :d]`` into ``L``; False if not positive definite."""
    for j in range(d):
        s = A[j, j]
        for q in range(j):
            s -= L[j, q] * L[j, q]
        if not s > 0.0:
            return False
        ljj = np.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, d):
            t = A[i, j]
            for q in range(j):
                t -= L[i, q] * L[j, q]
            L[i, j] = t / ljj
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _rank2_update(Pk, n, Ut, Gt, Zt, s00, s01, s10, s11, joseph, r0, r1, mk, update_mean):
    """``P <- P - U S^-1 U^T`` (standard) or the Joseph form, upper triangle; ``m += K r``.

    ``Ut`` holds ``U^T = H P`` (2 x n), ``S`` is given by its four entries. As
    :meth:`activeslam.estimators.ekf.KalmanFilter._sighting` (see there for the forms).
    """
    if not joseph and s00 > 0.0:
        l00 = np.sqrt(s00)
        l10 = 0.5 * (s01 + s10) / l00
        d11 = s11 - l10 * l10
        if d11 > 0.0:
            w00 = 1.0 / l00
            w11 = 1.0 / np.sqrt(d11)
            w10 = -l10 * w00 * w11
            for i in range(n):
                u0 = Ut[0, i]
                Gt[0, i] = w00 * u0
                Gt[1, i] = w10 * u0 + w11 * Ut[1, i]
            g0 = Gt[0]
            g1 = Gt[1]
            for i in range(n):
                v0 = g0[i]
                v1 = g1[i]
                # a slice and a loop from 0: vectorised (see the module docstring)
                row = Pk[i, i:]
                a0 = g0[i:]
                a1 = g1[i:]
                for q in range(n - i):
                    row[q] -= v0 * a0[q] + v1 * a1[q]
            if update_mean:
                e0 = w00 * r0
                e1 = w10 * r0 + w11 * r1
                for i in range(n):
                    mk[i] += g0[i] * e0
                for i in range(n):
                    mk[i] += g1[i] * e1
            return
    inv_det = 1.0 / (s00 * s11 - s01 * s10)
    i00 = s11 * inv_det
    i01 = -s01 * inv_det
    i10 = -s10 * inv_det
    i11 = s00 * inv_det
    for i in range(n):
        u0 = Ut[0, i]
        u1 = Ut[1, i]
        k0 = i00 * u0 + i01 * u1
        k1 = i10 * u0 + i11 * u1
        Gt[0, i] = k0
        Gt[1, i] = k1
        if joseph:
            Zt[0, i] = 0.5 * (s00 * k0 + s10 * k1) - u0
            Zt[1, i] = 0.5 * (s01 * k0 + s11 * k1) - u1
        else:
            Zt[0, i] = -0.5 * u0
            Zt[1, i] = -0.5 * u1
    g0 = Gt[0]
    g1 = Gt[1]
    f0 = Zt[0]
    f1 = Zt[1]
    for i in range(n):
        k0 = g0[i]
        k1 = g1[i]
        y0 = f0[i]
        y1 = f1[i]
        row = Pk[i, i:]
        a0 = g0[i:]
        a1 = g1[i:]
        b0 = f0[i:]
        b1 = f1[i:]
        for q in range(n - i):
            row[q] += (k0 * b0[q] + k1 * b1[q]) + (a0[q] * y0 + a1[q] * y1)
    if update_mean:
        for i in range(n):
            mk[i] += g0[i] * r0
        for i in range(n):
            mk[i] += g1[i] * r1


# ------------------------------------------------------------------- the kernel's arguments
class State(NamedTuple):
    """What a block of steps advances, in place: ``cov (K, n, n)`` (exactly symmetric),
    ``mean (K, n)`` estimates and ``truth (K, n)`` true states (the same array as ``mean`` when
    neither noisy nor the UKF: the truth is then the mean).
    """

    cov: np.ndarray
    mean: np.ndarray
    truth: np.ndarray


class Inputs(NamedTuple):
    """The block's inputs (B steps): ``controls (K, B, R, 2)`` ``(V, omega)``; ``sense (B,)``
    bool, measure after step ``b``; ``noisy``, simulate process and measurement noise from the
    standard-normal draws ``noise_w (B, K, R, 2)`` and ``noise_v (B, K, J, 2)`` (any shape when
    not ``noisy``).
    """

    controls: np.ndarray
    sense: np.ndarray
    noisy: bool
    noise_w: np.ndarray
    noise_v: np.ndarray


class Model(NamedTuple):
    """The system's constants: step ``dt``, ``wheel_base`` (alpha), ``sensing_range``;
    ``wheel_std, wheel_var (R, 2)`` std and variance of the per-step wheel increments;
    ``cols (J, 5)`` int64 touched state columns of each sighting; ``meas_std, meas_var (J, 2)``
    its measurement noise; ``robot_target (J,)`` bool, its target is a robot; obstacles
    ``centers (O, 2)``, ``radii (O,)`` (for the clearance).
    """

    dt: float
    wheel_base: float
    sensing_range: float
    wheel_std: np.ndarray
    wheel_var: np.ndarray
    cols: np.ndarray
    meas_std: np.ndarray
    meas_var: np.ndarray
    robot_target: np.ndarray
    centers: np.ndarray
    radii: np.ndarray


class Filter(NamedTuple):
    """``mode`` (``EKF_MODE``, ``JOSEPH_MODE`` or ``UKF_MODE``) and the UKF weights
    ``(Wm_0, Wc_0, Wm_i = Wc_i, c)`` of the predict's ``3R``-dimensional (``ukf_predict``) and
    the update's 5-dimensional (``ukf_update``) sigma-point sets (zeros for the EKFs).
    """

    mode: int
    ukf_predict: np.ndarray
    ukf_update: np.ndarray


class Tallies(NamedTuple):
    """``(K,)`` accumulators: int64 ``landmark_sightings``, ``robot_sightings``,
    ``mutual_steps``; ``information_gain``, ``min_clearance``; int64 ``fail``, set to 1 where a
    UKF sigma-point covariance was not positive definite (the caller then reruns the batch on
    the reference path, whose square root has the jitter fallbacks).
    """

    landmark_sightings: np.ndarray
    robot_sightings: np.ndarray
    mutual_steps: np.ndarray
    information_gain: np.ndarray
    min_clearance: np.ndarray
    fail: np.ndarray


class Record(NamedTuple):
    """The per-step record, kept when ``on`` at step index ``offset + b + 1``:
    ``true, est (K, N+1, R, 3)``, ``cov (K, N+1, R, 3, 3)`` (each robot's pose block),
    ``trace (K, N+1)``, ``visible (K, N+1, J)`` (any shape when not ``on``).
    """

    on: bool
    offset: int
    true: np.ndarray
    est: np.ndarray
    cov: np.ndarray
    trace: np.ndarray
    visible: np.ndarray


class ModelCache(FunctionCache):
    """numba's on-disk cache of a kernel, its key extended by the fingerprint of the equations
    the kernel inlines: numba keys a cached function by its own source file and bytecode only,
    and would otherwise load a kernel compiled from equations that have since changed.
    """

    def __init__(self, py_func, fingerprint: str) -> None:
        super().__init__(py_func)
        self._fingerprint = fingerprint

    def _index_key(self, sig, codegen):
        return (*super()._index_key(sig, codegen), self._fingerprint)

    def holds_compiled(self, codegen) -> bool:
        """Whether the cache holds this kernel (for any signature: it has one)."""
        try:
            index = self._cache_file._load_index()
        except Exception:  # an unreadable index: numba recompiles, and so do we say
            return False
        own = self._index_key(None, codegen)[1:]
        return any(tuple(key[1:]) == own for key in index)


# -------------------------------------------------------------------------------- the kernel
def _sample_of(ukf_family: bool) -> Callable[..., None]:
    """The Python source of one sample's rollout through a block of steps, for one filter
    family: the UKF's (``ukf_family``) or the EKFs'; ``UKF`` is a compile-time constant of the
    closure, so numba prunes the other family's branches.
    """
    UKF = ukf_family

    def advance_sample(k, state, inputs, system, filt, tallies, record):
        """Advance sample ``k`` through the block, in place (arguments: :func:`kernel`)."""
        P, m, truth = state
        controls, sense, noisy, noise_w, noise_v = inputs
        dt, alpha, sensing_range, wheel_std, wheel_var, cols = system[0:6]
        meas_std, meas_var, robot_target, centers, radii = system[6:11]
        mode, ukf_p, ukf_u = filt
        lm_sight, rb_sight, mutual, info_gain, min_clear, fail = tallies
        rec_on, s_off, rec_true, rec_est, rec_cov, rec_trace, rec_vis = record
        n = m.shape[1]
        B, R = controls.shape[1], controls.shape[2]
        J = cols.shape[0]
        n_obstacles = radii.shape[0]
        nr = 3 * R
        joseph = mode == JOSEPH_MODE
        track = noisy or UKF  # the truth is a separate state
        Pk = P[k]
        mk = m[k]
        tk = truth[k]
        a = np.empty(R)  # the Jacobian's heading entries, Q and the EKF's next mean: all at
        b = np.empty(R)  # the prior mean heading
        Qr = np.empty((R, 3, 3))
        mnext = np.empty((R, 3))
        vis = np.empty(J, dtype=np.bool_)
        Ut = np.empty((2, n))
        Gt = np.empty((2, n))
        Zt = np.empty((2, n))
        rows = np.empty((5, n))
        M = np.empty((nr, nr))
        # UKF scratch: sigma points of the robot marginal (predict) and of a sighting (update)
        Lr = np.zeros((nr, nr))
        Yr = np.empty((2 * nr + 1, nr))
        Dr = np.empty((nr, nr))
        Tr = np.empty((nr, n))
        mr = np.empty(nr)
        Mc = np.empty((5, 5))
        Lc = np.zeros((5, 5))
        Zs = np.empty((11, 2))
        Hc = np.empty((2, 5))
        for s in range(B):
            # ---------------- motion of the truth (noisy: + g0 dW)
            if track:
                for r in range(R):
                    phi = tk[3 * r + 2]
                    x, y, h = eq.motion(
                        np,
                        tk[3 * r],
                        tk[3 * r + 1],
                        phi,
                        controls[k, s, r, 0],
                        controls[k, s, r, 1],
                        dt,
                    )
                    if noisy:
                        d0, d1, d2 = eq.noise_displacement(
                            eq.noise_gain(np, phi, alpha),
                            noise_w[s, k, r, 0] * wheel_std[r, 0],
                            noise_w[s, k, r, 1] * wheel_std[r, 1],
                        )
                        x, y, h = x + d0, y + d1, h + d2
                    tk[3 * r], tk[3 * r + 1], tk[3 * r + 2] = x, y, h
            # ---------------- at the prior mean: Jacobian, Q, the EKF's next mean
            for r in range(R):
                phi = mk[3 * r + 2]
                V = controls[k, s, r, 0]
                q = eq.process_noise(
                    eq.noise_gain(np, phi, alpha), wheel_var[r, 0], wheel_var[r, 1]
                )
                for i in range(3):
                    for jj in range(3):
                        Qr[r, i, jj] = q[i][jj]
                if not UKF:
                    a[r], b[r] = eq.motion_jacobian(np, phi, V, dt)
                    mnext[r, 0], mnext[r, 1], mnext[r, 2] = eq.motion(
                        np, mk[3 * r], mk[3 * r + 1], phi, V, controls[k, s, r, 1], dt
                    )
            # ---------------- robot block M (full, from the upper triangle)
            for i in range(nr):
                for jj in range(i, nr):
                    M[i, jj] = Pk[i, jj]
                    M[jj, i] = Pk[i, jj]
            if not UKF:
                # ------------ EKF predict: Phi P Phi^T (Jacobian at the prior mean)
                for r in range(R):
                    ix, iy, ip = 3 * r, 3 * r + 1, 3 * r + 2
                    ar, br = a[r], b[r]
                    rx, ry, rp = Pk[ix], Pk[iy], Pk[ip]
                    for i in range(nr, n):  # robot rows, landmark columns
                        rx[i] += ar * rp[i]
                        ry[i] += br * rp[i]
                    for i in range(nr):
                        M[ix, i] += ar * M[ip, i]
                        M[iy, i] += br * M[ip, i]
                for r in range(R):
                    ix, iy, ip = 3 * r, 3 * r + 1, 3 * r + 2
                    for i in range(nr):
                        M[i, ix] += a[r] * M[i, ip]
                        M[i, iy] += b[r] * M[i, ip]
            else:
                # ------------ UKF predict on the sigma points of the robot marginal
                wm0, wc0, w1, cs = ukf_p[0], ukf_p[1], ukf_p[2], ukf_p[3]
                if not _cholesky(M, Lr, nr):
                    fail[k] = 1
                    break
                for q in range(nr):
                    mr[q] = mk[q]
                npts = 2 * nr + 1
                for p in range(npts):
                    for q in range(nr):
                        if p == 0:
                            Yr[p, q] = mr[q]
                        elif p <= nr:
                            Yr[p, q] = mr[q] + cs * Lr[q, p - 1]
                        else:
                            Yr[p, q] = mr[q] - cs * Lr[q, p - 1 - nr]
                    for r in range(R):  # the motion f of every sigma point
                        o = 3 * r
                        Yr[p, o], Yr[p, o + 1], Yr[p, o + 2] = eq.motion(
                            np,
                            Yr[p, o],
                            Yr[p, o + 1],
                            Yr[p, o + 2],
                            controls[k, s, r, 0],
                            controls[k, s, r, 1],
                            dt,
                        )
                for q in range(nr):  # weighted mean (circular on the headings)
                    acc = wm0 * Yr[0, q]
                    for p in range(1, npts):
                        acc += w1 * Yr[p, q]
                    mr[q] = acc
                for r in range(R):
                    q = 3 * r + 2
                    ref = Yr[0, q]
                    ss = 0.0
                    cc = 0.0
                    for p in range(npts):
                        dd = _wrap(Yr[p, q] - ref)
                        w = wm0 if p == 0 else w1
                        ss += w * np.sin(dd)
                        cc += w * np.cos(dd)
                    mr[q] = ref + np.arctan2(ss, cc)
                for p in range(npts):  # deviations (wrapped on the headings), in place
                    for q in range(nr):
                        Yr[p, q] -= mr[q]
                    for r in range(R):
                        Yr[p, 3 * r + 2] = _wrap(Yr[p, 3 * r + 2])
                for q in range(nr):
                    for q2 in range(nr):
                        acc = wc0 * Yr[0, q] * Yr[0, q2]
                        for p in range(1, npts):
                            acc += w1 * Yr[p, q] * Yr[p, q2]
                        M[q, q2] = acc
                    for i in range(nr):  # D^T: column i = dev_{1+i} - dev_{1+nr+i}
                        Dr[q, i] = Yr[1 + i, q] - Yr[1 + nr + i, q]
                # robot-landmark block: A P_rl, A = w1 c D^T L^-1 (L^-1 P_rl by substitution)
                for i in range(nr):
                    for col in range(nr, n):
                        t = Pk[i, col]
                        for q in range(i):
                            t -= Lr[i, q] * Tr[q, col]
                        Tr[i, col] = t / Lr[i, i]
                scale = w1 * cs
                for q in range(nr):
                    row = Pk[q]
                    for col in range(nr, n):
                        row[col] = 0.0
                    for i in range(nr):
                        f = scale * Dr[q, i]
                        for col in range(nr, n):
                            row[col] += f * Tr[i, col]
            # ---------------- + Q at the prior mean, symmetrise the robot block, write back
            for r in range(R):
                o = 3 * r
                for i in range(3):
                    for jj in range(3):
                        M[o + i, o + jj] += Qr[r, i, jj]
            for i in range(nr):
                Pk[i, i] = M[i, i]
                for jj in range(i + 1, nr):
                    Pk[i, jj] = 0.5 * (M[i, jj] + M[jj, i])
            # ---------------- the mean
            for r in range(R):
                for q in range(3):
                    mk[3 * r + q] = mr[3 * r + q] if UKF else mnext[r, q]
            # ---------------- clearance of the true robots
            for r in range(R):
                for o in range(n_obstacles):
                    dx = tk[3 * r] - centers[o, 0]
                    dy = tk[3 * r + 1] - centers[o, 1]
                    d = np.sqrt(dx * dx + dy * dy) - radii[o]
                    min_clear[k] = min(min_clear[k], d)
            if sense[s]:
                # ------------ sightings on the truth, counters
                any_robot = False
                for j in range(J):
                    c0, c1, c3, c4 = cols[j, 0], cols[j, 1], cols[j, 3], cols[j, 4]
                    margin = eq.sensing_margin(tk[c3] - tk[c0], tk[c4] - tk[c1], sensing_range)
                    vis[j] = margin >= 0
                    if vis[j]:
                        if robot_target[j]:
                            rb_sight[k] += 1
                            any_robot = True
                        else:
                            lm_sight[k] += 1
                if any_robot:
                    mutual[k] += 1
                tr_pred = 0.0
                for i in range(n):
                    tr_pred += Pk[i, i]
                # ------------ sequential updates in pairs order
                for j in range(J):
                    if not vis[j]:
                        continue
                    # the five touched rows of the symmetric P, from its upper triangle
                    for q in range(5):
                        cq = cols[j, q]
                        for i in range(cq):
                            rows[q, i] = Pk[i, cq]
                        dst = rows[q, cq:]
                        src = Pk[cq, cq:]
                        for i in range(n - cq):
                            dst[i] = src[i]
                    c0, c1, c2, c3, c4 = (
                        cols[j, 0],
                        cols[j, 1],
                        cols[j, 2],
                        cols[j, 3],
                        cols[j, 4],
                    )
                    y0 = 0.0
                    y1 = 0.0
                    if track:
                        y0, y1 = eq.relative_position(np, tk[c2], tk[c3] - tk[c0], tk[c4] - tk[c1])
                        if noisy:
                            y0 = y0 + noise_v[s, k, j, 0] * meas_std[j, 0]
                            y1 = y1 + noise_v[s, k, j, 1] * meas_std[j, 1]
                    if not UKF:
                        phi, dx, dy = mk[c2], mk[c3] - mk[c0], mk[c4] - mk[c1]
                        z0, z1 = eq.relative_position(np, phi, dx, dy)
                        h0, h1 = eq.relative_position_jacobian(np, phi, dx, dy)
                        for q in range(5):  # H on columns cols[j]
                            Hc[0, q] = h0[q]
                            Hc[1, q] = h1[q]
                    else:
                        # 11 sigma points of the 5 touched states; H~ = w1 c (L^-T D)^T
                        wm0, wc0, w1, cs = ukf_u[0], ukf_u[1], ukf_u[2], ukf_u[3]
                        for q in range(5):
                            for q2 in range(5):
                                Mc[q, q2] = rows[q, cols[j, q2]]
                        if not _cholesky(Mc, Lc, 5):
                            fail[k] = 1
                            break
                        for p in range(11):
                            xs0 = mk[c0]
                            xs1 = mk[c1]
                            xs2 = mk[c2]
                            xs3 = mk[c3]
                            xs4 = mk[c4]
                            if p >= 1:
                                i = (p - 1) % 5
                                if p <= 5:
                                    xs0 = xs0 + cs * Lc[0, i]
                                    xs1 = xs1 + cs * Lc[1, i]
                                    xs2 = xs2 + cs * Lc[2, i]
                                    xs3 = xs3 + cs * Lc[3, i]
                                    xs4 = xs4 + cs * Lc[4, i]
                                else:
                                    xs0 = xs0 - cs * Lc[0, i]
                                    xs1 = xs1 - cs * Lc[1, i]
                                    xs2 = xs2 - cs * Lc[2, i]
                                    xs3 = xs3 - cs * Lc[3, i]
                                    xs4 = xs4 - cs * Lc[4, i]
                            Zs[p, 0], Zs[p, 1] = eq.relative_position(np, xs2, xs3 - xs0, xs4 - xs1)
                        z0 = wm0 * Zs[0, 0]
                        z1 = wm0 * Zs[0, 1]
                        for p in range(1, 11):
                            z0 += w1 * Zs[p, 0]
                            z1 += w1 * Zs[p, 1]
                        for p in range(11):
                            Zs[p, 0] -= z0
                            Zs[p, 1] -= z1
                        # D (5 x 2) = dZ_{1..5} - dZ_{6..10}; H~^T = w1 c L^-T D (back subst.)
                        for t in range(2):
                            for q in range(4, -1, -1):
                                acc = Zs[1 + q, t] - Zs[6 + q, t]
                                for q2 in range(q + 1, 5):
                                    acc -= Lc[q2, q] * Hc[t, q2]
                                Hc[t, q] = acc / Lc[q, q]
                            for q in range(5):
                                Hc[t, q] = (w1 * cs) * Hc[t, q]
                    # U^T = H P from the touched rows
                    h00, h01, h02, h03, h04 = Hc[0, 0], Hc[0, 1], Hc[0, 2], Hc[0, 3], Hc[0, 4]
                    h10, h11, h12, h13, h14 = Hc[1, 0], Hc[1, 1], Hc[1, 2], Hc[1, 3], Hc[1, 4]
                    for i in range(n):
                        p0, p1, p2, p3, p4 = (
                            rows[0, i],
                            rows[1, i],
                            rows[2, i],
                            rows[3, i],
                            rows[4, i],
                        )
                        Ut[0, i] = h00 * p0 + h01 * p1 + h02 * p2 + h03 * p3 + h04 * p4
                        Ut[1, i] = h10 * p0 + h11 * p1 + h12 * p2 + h13 * p3 + h14 * p4
                    if not UKF:
                        s00 = (
                            Ut[0, c0] * h00
                            + Ut[0, c1] * h01
                            + Ut[0, c2] * h02
                            + Ut[0, c3] * h03
                            + Ut[0, c4] * h04
                        ) + meas_var[j, 0]
                        s01 = (
                            Ut[0, c0] * h10
                            + Ut[0, c1] * h11
                            + Ut[0, c2] * h12
                            + Ut[0, c3] * h13
                            + Ut[0, c4] * h14
                        )
                        s10 = (
                            Ut[1, c0] * h00
                            + Ut[1, c1] * h01
                            + Ut[1, c2] * h02
                            + Ut[1, c3] * h03
                            + Ut[1, c4] * h04
                        )
                        s11 = (
                            Ut[1, c0] * h10
                            + Ut[1, c1] * h11
                            + Ut[1, c2] * h12
                            + Ut[1, c3] * h13
                            + Ut[1, c4] * h14
                        ) + meas_var[j, 1]
                    else:
                        s00 = wc0 * Zs[0, 0] * Zs[0, 0]
                        s01 = wc0 * Zs[0, 0] * Zs[0, 1]
                        s10 = wc0 * Zs[0, 1] * Zs[0, 0]
                        s11 = wc0 * Zs[0, 1] * Zs[0, 1]
                        for p in range(1, 11):
                            s00 += w1 * Zs[p, 0] * Zs[p, 0]
                            s01 += w1 * Zs[p, 0] * Zs[p, 1]
                            s10 += w1 * Zs[p, 1] * Zs[p, 0]
                            s11 += w1 * Zs[p, 1] * Zs[p, 1]
                        s00 += meas_var[j, 0]
                        s11 += meas_var[j, 1]
                        s01 = 0.5 * (s01 + s10)
                        s10 = s01
                    _rank2_update(
                        Pk,
                        n,
                        Ut,
                        Gt,
                        Zt,
                        s00,
                        s01,
                        s10,
                        s11,
                        joseph,
                        y0 - z0,
                        y1 - z1,
                        mk,
                        track,
                    )
                if fail[k]:
                    break
                tr_post = 0.0
                for i in range(n):
                    tr_post += Pk[i, i]
                info_gain[k] += tr_post - tr_pred
            if rec_on:
                g = s_off + s + 1
                tr = 0.0
                for i in range(n):
                    tr += Pk[i, i]
                rec_trace[k, g] = tr
                for r in range(R):
                    for q in range(3):
                        rec_true[k, g, r, q] = tk[3 * r + q]
                        rec_est[k, g, r, q] = mk[3 * r + q]
                    for i0 in range(3):  # the upper triangle is the current one
                        for i1 in range(i0, 3):
                            v = Pk[3 * r + i0, 3 * r + i1]
                            rec_cov[k, g, r, i0, i1] = v
                            rec_cov[k, g, r, i1, i0] = v
                if sense[s]:
                    for j in range(J):
                        rec_vis[k, g, j] = vis[j]
        # mirror the upper triangle: the caller sees the full symmetric matrix
        for i in range(n):
            for jj in range(i + 1, n):
                Pk[jj, i] = Pk[i, jj]

    return _named(advance_sample, ukf_family)


def _named(fn: Callable[..., None], ukf_family: bool) -> Callable[..., None]:
    """``fn`` with its family in its ``__qualname__``: numba names a function's cache files by
    qualified name and line, so the two families' closures of one source would share an index
    file, and processes compiling different families at once could each write an entry numbered
    for the other's machine code (docs/decisions.md: a cached UKF kernel that disagreed with its
    own code).
    """
    fn.__qualname__ = f"{fn.__qualname__}_{'ukf' if ukf_family else 'ekf'}"
    return fn


def _compiled(fn: Callable[..., None], **options) -> Any:
    """``fn`` compiled with numba, cached on disk under a key that includes the equations'
    fingerprint (:class:`ModelCache`).
    """
    dispatcher = njit(nogil=True, **options)(fn)
    dispatcher._cache = ModelCache(dispatcher.py_func, eq.fingerprint)
    return dispatcher


_ekf_sample = _compiled(_sample_of(False))
_ukf_sample = _compiled(_sample_of(True))


def _rollout_block_of(ukf_family: bool) -> Callable[..., None]:
    """The Python source of the kernel of one filter family: the samples, spread over the
    threads, each advanced by its family's sample function.
    """
    UKF = ukf_family

    def rollout_block(state, inputs, system, filt, tallies, record):
        """Advance K rollouts through ``inputs.controls.shape[1]`` steps, in place."""
        for k in prange(state.mean.shape[0]):
            if UKF:
                _ukf_sample(k, state, inputs, system, filt, tallies, record)
            else:
                _ekf_sample(k, state, inputs, system, filt, tallies, record)

    return _named(rollout_block, ukf_family)


_KERNELS: dict[bool, Any] = {}


def kernel(ukf_family: bool):
    """The compiled kernel of the UKF (``ukf_family``) or of the EKFs, built on first use.

    ``rollout_block(state, inputs, system, filt, tallies, record)`` advances K rollouts through
    a block of steps in place (:class:`State`, :class:`Inputs`, :class:`Model`, :class:`Filter`,
    :class:`Tallies`, :class:`Record`).
    """
    if ukf_family not in _KERNELS:
        _KERNELS[ukf_family] = _compiled(_rollout_block_of(ukf_family), parallel=True)
    return _KERNELS[ukf_family]


def interpreted(ukf_family: bool, equations: types.ModuleType = model) -> Callable[..., None]:
    """The kernel of :func:`kernel` as plain Python (``prange`` a ``range``), calling the plain
    functions of ``equations``: the compiled kernel's own code, for tests and debugging (slow:
    tiny batches only). ``simulate_batch(..., rollout_block=interpreted(...))`` runs it.
    """
    namespace = dict(globals())
    namespace.update(
        eq=compile_equations(equations, jit=False),
        prange=range,
        _wrap=_wrap.py_func,
        _cholesky=_cholesky.py_func,
        _rank2_update=_rank2_update.py_func,
    )

    def rebuilt(fn: Callable[..., None]) -> Callable[..., None]:
        code = fn.__code__
        closure = fn.__closure__
        return types.FunctionType(code, namespace, fn.__name__, None, closure)

    namespace["_ekf_sample"] = rebuilt(_sample_of(False))
    namespace["_ukf_sample"] = rebuilt(_sample_of(True))
    return rebuilt(_rollout_block_of(ukf_family))


def announce_compile(ukf_family: bool, stream=None) -> bool:
    """Print one line to ``stream`` (stderr) before a kernel compiles: what compiles, that it
    happens once per machine, where the cache lives. Silent once the kernel is loaded in this
    process or when its cache holds it. Returns whether it printed.
    """
    dispatcher = kernel(ukf_family)
    if dispatcher.overloads:
        return False
    cache = dispatcher._cache
    if cache.holds_compiled(dispatcher.targetctx.codegen()):
        return False
    family = "UKF" if ukf_family else "EKF"
    print(
        f"activeslam: compiling the {family} rollout kernel with numba (tens of seconds), "
        f"once per machine and version; cached in {cache.cache_path}",
        file=sys.stderr if stream is None else stream,
        flush=True,
    )
    return True


#: noise draws per compiled block are capped at this many doubles (bounds the memory)
NOISE_BLOCK_DOUBLES = 1 << 21  # 16 MB
#: compiled rollouts of fewer sample-steps than this run on one thread: that is a few ms of work,
#: and on a loaded machine starting the parallel region can cost more than the work itself (the
#: second thread has to be scheduled before the region can finish; numbers: docs/decisions.md)
PARALLEL_MIN_SAMPLE_STEPS = 4096


def _ukf_weights(estimator, d: int) -> np.ndarray:
    """``(Wm_0, Wc_0, Wm_i = Wc_i, c)`` of a ``d``-dimensional sigma-point set."""
    Wm, Wc, c = estimator.weights(d)
    return np.array([Wm[0], Wc[0], Wm[1], c], dtype=float)


def model_arrays(system: System, obstacles: Sequence[Obstacle]) -> Model:
    """The kernel's :class:`Model` of ``system`` and the obstacles."""
    J = system.n_measurements
    obs = system.pairs[:, 0]
    wheel_var = np.ascontiguousarray(system.wheel_increment_var, dtype=float)
    return Model(
        dt=float(system.dt),
        wheel_base=float(system.wheel_base),
        sensing_range=float(system.sensing_range),
        wheel_std=np.sqrt(wheel_var),
        wheel_var=wheel_var,
        cols=np.array([system.measurement_columns(j) for j in range(J)], dtype=np.int64).reshape(
            J, 5
        ),
        meas_std=np.ascontiguousarray(system.measurement_noise_std[obs], dtype=float).reshape(J, 2),
        meas_var=np.ascontiguousarray(
            np.array([np.diag(system.measurement_noise(j)) for j in range(J)], dtype=float)
        ).reshape(J, 2),
        robot_target=np.ascontiguousarray(system.pairs[:, 1] < system.n_robots),
        centers=np.array([o.center for o in obstacles], dtype=float).reshape(-1, 2),
        radii=np.array([o.radius for o in obstacles], dtype=float).reshape(-1),
    )


def simulate_batch(
    system: System,
    mode: int,
    estimator: Estimator,
    truth: np.ndarray,
    prior: Belief,
    controls: np.ndarray,
    # a np.random.Generator, or None (noise-free); Any, as the body tests it as `noisy`, which
    # mypy does not narrow
    rng: Any,
    obstacles: Sequence[Obstacle],
    sense: np.ndarray,
    record: bool,
    rollout_block: Callable[..., None] | None = None,
) -> RolloutBatch | None:
    """The compiled rollout behind :func:`activeslam.rollout.simulate.simulate`, fed the
    reference's noise stream; returns its :class:`~activeslam.rollout.batch.RolloutBatch`, or
    ``None`` when a UKF sigma-point covariance was not positive definite (the caller reruns on the
    reference path). ``rollout_block``: the kernel to run (default: the compiled one of the
    estimator's family, :func:`kernel`; :func:`interpreted` gives another).
    """
    K, N = controls.shape[:2]
    R, J = system.n_robots, system.n_measurements
    P = np.ascontiguousarray(prior.cov, dtype=float).copy()
    m = np.ascontiguousarray(prior.mean, dtype=float).copy()
    truth = np.ascontiguousarray(truth, dtype=float).copy()
    noisy = rng is not None
    ukf = mode == UKF_MODE
    track = noisy or ukf
    consts = model_arrays(system, obstacles)
    if ukf:
        filt = Filter(int(mode), _ukf_weights(estimator, 3 * R), _ukf_weights(estimator, 5))
    else:
        filt = Filter(int(mode), np.zeros(4), np.zeros(4))
    tallies = Tallies(
        np.zeros(K, dtype=np.int64),
        np.zeros(K, dtype=np.int64),
        np.zeros(K, dtype=np.int64),
        np.zeros(K),
        np.full(K, np.inf),
        np.zeros(K, dtype=np.int64),
    )
    if len(consts.radii):
        xy = truth[:, : 3 * R].reshape(K, R, 3)[..., :2]
        d = np.linalg.norm(xy[:, :, None, :] - consts.centers[None, None], axis=-1) - consts.radii
        tallies.min_clearance[:] = np.minimum(tallies.min_clearance, d.min(axis=(1, 2)))
    if record:
        rec = Record(
            True,
            0,
            np.empty((K, N + 1, R, 3)),
            np.empty((K, N + 1, R, 3)),
            np.empty((K, N + 1, R, 3, 3)),
            np.empty((K, N + 1)),
            np.zeros((K, N + 1, J), dtype=bool),
        )
        rec.true[:, 0] = truth[:, : 3 * R].reshape(K, R, 3)
        rec.est[:, 0] = m[:, : 3 * R].reshape(K, R, 3)
        for r in range(R):
            rec.cov[:, 0, r] = P[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3]
        rec.trace[:, 0] = np.einsum("kii->k", P)
    else:
        none4 = np.zeros((0, 0, 0, 0))
        none5 = np.zeros((0, 0, 0, 0, 0))
        rec = Record(False, 0, none4, none4, none5, np.zeros((0, 0)), np.zeros((0, 0, 0), bool))
    state = State(P, m, truth if track else m)
    per_step = K * 2 * (R + J)
    block = max(1, min(N, NOISE_BLOCK_DOUBLES // max(per_step, 1))) if noisy else max(N, 1)
    empty = np.zeros((0, 0, 0, 0))
    if rollout_block is None:
        rollout_block = kernel(ukf)
        announce_compile(ukf)
    threads = numba.get_num_threads()
    if K * N < PARALLEL_MIN_SAMPLE_STEPS:
        numba.set_num_threads(1)
    try:
        for s0 in range(0, N, block):
            s1 = min(N, s0 + block)
            if noisy:
                e = rng.standard_normal((s1 - s0, per_step))
                nw = np.ascontiguousarray(e[:, : K * 2 * R].reshape(s1 - s0, K, R, 2))
                nv = np.ascontiguousarray(e[:, K * 2 * R :].reshape(s1 - s0, K, J, 2))
            else:
                nw = nv = empty
            inputs = Inputs(
                np.ascontiguousarray(controls[:, s0:s1]),
                np.ascontiguousarray(sense[s0:s1]),
                noisy,
                nw,
                nv,
            )
            rollout_block(state, inputs, consts, filt, tallies, rec._replace(offset=s0))
            if tallies.fail.any():
                return None
    finally:
        numba.set_num_threads(threads)
    final_true = truth if track else m.copy()
    control_sq = (controls[..., 1] ** 2).sum(axis=(1, 2)) * system.dt
    recording = None
    if record:
        lms = m[:, 3 * R :].reshape(K, system.n_landmarks, 2)
        var = np.diagonal(rec.cov, axis1=-2, axis2=-1).copy()
        recording = Recording(rec.true, rec.est, var, rec.trace, rec.visible, lms.copy(), rec.cov)
    return RolloutBatch(
        final_true,
        Belief(m, P),
        tallies.landmark_sightings,
        tallies.robot_sightings,
        tallies.mutual_steps,
        tallies.information_gain,
        control_sq,
        tallies.min_clearance,
        N,
        int(sense.sum()),
        recording,
    )
