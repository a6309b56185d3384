"""Batched rollouts: simulate K plans with the chosen estimator running along.

For each of K control sequences ``u (K, N, R, 2)`` the true state is propagated (with wheel-speed
noise, or without) and measured (with measurement noise, or the noise-free, maximum-likelihood
measurements), and the estimator is run along it::

    x_{k+1} = f(x_k, u_k) + G0 dW_k                    (true state)
    belief  = predict(belief, u_k)                    (every step)
    belief  = update(belief, y_{k+1})                 (only at sensing steps)

A step is a *sensing step* when a sensor tick falls in ``(t_k, t_{k+1}]``
(:meth:`~activeslam.model.system.System.sensing_steps`): measurements, the estimator update and
everything counted from them (sightings, mutual-sight steps, information gain) happen only
there, so that these quantities mean the same per second whatever ``dt`` is.

In the noisy mode the estimator's prior mean is the true initial state plus a draw from the prior
covariance, so the estimation error is consistent with the prior. In the noise-free mode
(``rng=None``) truth and estimate coincide and only the covariance evolves: the deterministic
belief rollout the planners optimise by default.

What the costs and the result table need is accumulated on the fly (sightings, information gain,
obstacle clearance, control effort); the full per-step record that the figures need is kept only
when ``record=True`` (meant for a handful of plans).

Measurements are taken, and the estimator updated, only at the sensing steps (``sense (N,)``
bool, entry k: after motion step k); the estimator predicts at every step, and the sighting
counters and the information gain accumulate only at sensing steps.

Random numbers, in one documented order so that every backend consumes the same stream: first
the prior draw ``(K, n)`` standard normals (noisy mode only), then per step ``k`` the wheel
increments ``(K, R, 2)`` followed by the measurement noise ``(K, J, 2)`` (drawn at every step,
sensing or not). The numpy path draws step by step; the compiled path draws a block of steps at
once as ``(steps, K*2R + K*2J)``, which is the same stream.

Backends (``backend``): ``"numpy"`` runs the estimator's own ``predict`` / ``update`` (the
reference, any :class:`~activeslam.estimators.base.Estimator`); ``"numba"`` runs the compiled
kernel of :mod:`activeslam.rollout.kernel`, which exists for exactly the built-in
:class:`~activeslam.estimators.ekf.EKF` and :class:`~activeslam.estimators.ekf.JosephEKF` on their
structured path and :class:`~activeslam.estimators.ukf.UKF` on its local path, on the built-in
:class:`~activeslam.model.system.System` (a subclass -- a user's plug-in -- may change the maths,
so it never silently runs the built-in kernel), with or without ``record``; ``"auto"`` (default)
picks the kernel where it applies, the reference otherwise. ``"torch"`` runs the reference
itself -- this module's loop, the :class:`~activeslam.model.system.System` methods and the
estimator's ``predict`` / ``update``, all written once on the array API
(:mod:`activeslam.core.arrays`) -- on float64 torch tensors on ``device`` (``"cpu"`` or
``"cuda"``): one code, so it matches numpy to round-off (``tests/test_torch_backend.py``). It
takes estimators and systems that declare ``array_api = True`` (every built-in estimator: the
EKF, the Joseph EKF, the UKF and the Joseph UKF, on either of their paths; a plug-in opts in the
same way, and one that does not is refused naming ``backend``), draws the noise from the same numpy
stream (moved to the device), and returns numpy arrays, as every backend does. Sighting visibility
drives the filters' control flow and is read on the host once per step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from activeslam.core.arrays import namespace, to_numpy, torch_device
from activeslam.core.linalg import psd_sqrt, wrap_angle
from activeslam.core.types import Belief, Measurements
from activeslam.estimators.base import Estimator
from activeslam.estimators.ekf import EKF, JosephEKF
from activeslam.estimators.ukf import UKF
from activeslam.model.scenario import Obstacle
from activeslam.model.system import System
from activeslam.rollout.batch import Recording, RolloutBatch

BACKENDS = ("auto", "numpy", "numba", "torch")
#: exactly these estimator classes have a compiled kernel (value: the kernel's mode,
#: activeslam.rollout.kernel.EKF_MODE / JOSEPH_MODE / UKF_MODE)
_KERNELS = {EKF: 0, JosephEKF: 1, UKF: 2}


def _trace(P):
    return np.einsum("kii->k", P) if isinstance(P, np.ndarray) else namespace(P).linalg.trace(P)


def _robot_xy(x: np.ndarray, n_robots: int) -> np.ndarray:
    return x[:, : 3 * n_robots].reshape(x.shape[0], n_robots, 3)[..., :2]


def simulate(
    system: System,
    estimator: Estimator,
    x0: np.ndarray,
    prior_cov: np.ndarray,
    controls: np.ndarray,
    rng: np.random.Generator | None = None,
    obstacles: Sequence[Obstacle] = (),
    record: bool = False,
    backend: str = "auto",
    device: str = "cpu",
    initial_belief: Belief | None = None,
    first_step: int = 0,
    truth_noise_scale: float = 1.0,
) -> RolloutBatch:
    """Roll out K control sequences.

    Args:
        system: the SLAM model.
        estimator: any :class:`~activeslam.estimators.base.Estimator`.
        x0: ``(n,)`` true initial state (start poses, true landmarks).
        prior_cov: ``(n, n)`` initial covariance.
        controls: ``(K, N, R, 2)`` = ``(V, omega)`` per step and robot.
        rng: noise source; ``None`` for the noise-free (maximum-likelihood) rollout.
        obstacles: sequence of :class:`~activeslam.model.scenario.Obstacle` (for the clearance).
        record: keep the per-step :class:`Recording` (not on ``backend="torch"``).
        backend: ``"auto"``, ``"numpy"``, ``"numba"`` or ``"torch"`` (see the module docstring).
        device: where ``backend="torch"`` computes (``"cpu"``, ``"cuda"``, ``"cuda:1"``...);
            the other backends run on ``"cpu"`` only (:func:`check_device`).
        initial_belief: ``None`` (default): the belief starts at the prior above (drawn around
            ``x0`` in the noisy mode). Else the filter's belief ``mean (K, n)``, ``cov (K, n,
            n)`` at the first step, used as it is (no prior draw), with ``x0`` the true state
            ``(n,)`` or ``(K, n)`` and ``prior_cov`` unused: a rollout that continues an
            execution (:mod:`activeslam.planning.closed_loop`).
        first_step: the index of the first step on the sensor's clock, so that a continued
            rollout senses at the same steps as the whole one (default 0).
    """
    controls = np.asarray(controls, dtype=float)
    if controls.ndim != 4 or controls.shape[2:] != (system.n_robots, 2):
        raise ValueError(
            f"controls: expected shape (K, N, {system.n_robots}, 2), got {controls.shape}"
        )
    check_backend(system, estimator, backend)
    use_kernel = kernel_applies(system, estimator)
    device = check_device(backend, device)
    if backend == "torch" and record:
        raise ValueError(
            "backend: 'torch' keeps no per-step recording; record=True runs on "
            "backend=numpy (PlanningProblem.simulate does that by itself)"
        )
    if not truth_noise_scale > 0:
        raise ValueError(f"truth_noise_scale: expected > 0, got {truth_noise_scale!r}")
    if backend in ("numpy", "torch") or truth_noise_scale != 1.0:
        use_kernel = False
    K, N = controls.shape[:2]
    R = system.n_robots
    sense = system.sensing_steps(first_step + N)[first_step:]
    if initial_belief is not None:
        prior = initial_belief
        truth = np.array(np.broadcast_to(np.asarray(x0, dtype=float), prior.mean.shape))
    else:
        prior = Belief.tile(x0, prior_cov, K)
        truth = prior.mean.copy()
    if rng is not None and initial_belief is None:
        root = psd_sqrt(prior.cov[0], method="eigh")  # a square root allowing zero variances
        prior = Belief(truth + rng.standard_normal((K, system.n)) @ root.T, prior.cov)
    if use_kernel:
        from activeslam.rollout.kernel import simulate_batch  # imports numba: only on this path

        state = None if rng is None else rng.bit_generator.state
        out = simulate_batch(
            system,
            _KERNELS[type(estimator)],
            estimator,
            truth,
            prior,
            controls,
            rng,
            obstacles,
            sense,
            record,
        )
        if out is not None:
            return out
        if rng is not None and state is not None:  # a UKF square root needed the reference's
            rng.bit_generator.state = state  # fallbacks: rerun there
    # the reference loop, written once on the array API: numpy, or torch tensors on `device`
    if backend == "torch":
        import torch
        from array_api_compat import array_namespace

        xp = array_namespace(torch.empty(0))

        def put(a):
            return torch.as_tensor(np.asarray(a), device=device)
    else:
        xp = np

        def put(a):
            return a

    belief = Belief(put(prior.mean), put(prior.cov))
    truth = put(truth)
    controls_host, controls = controls, put(controls)
    J = system.n_measurements
    meas_std = put(system.measurement_noise_std[system.pairs[:, 0]])  # (J, 2)

    is_robot_target = put(system.pairs[:, 1] < R)  # (J,)
    is_landmark_target = put(system.pairs[:, 1] >= R)
    landmark_sightings = put(np.zeros(K, dtype=np.int64))
    robot_sightings = put(np.zeros(K, dtype=np.int64))
    mutual_steps = put(np.zeros(K, dtype=np.int64))
    info_gain = put(np.zeros(K))
    centers = put(np.array([o.center for o in obstacles], dtype=float).reshape(-1, 2))
    radii = put(np.array([o.radius for o in obstacles], dtype=float))
    min_clearance = put(np.full(K, np.inf))

    def clearance(x):
        if len(obstacles) == 0:
            return min_clearance
        diff = _robot_xy(x, R)[:, :, None, :] - centers[None, None]  # (K, R, O, 2)
        d = xp.sqrt(xp.sum(diff * diff, axis=-1)) - radii
        return xp.min(d, axis=(1, 2))

    min_clearance = xp.minimum(min_clearance, clearance(truth))
    if record:
        true_poses = np.empty((K, N + 1, R, 3))
        est_poses = np.empty((K, N + 1, R, 3))
        pose_cov = np.empty((K, N + 1, R, 3, 3))
        traces = np.empty((K, N + 1))
        visible_rec = np.zeros((K, N + 1, J), dtype=bool)

        def store(k, truth_k, bel):
            true_poses[:, k] = truth_k[:, : 3 * R].reshape(K, R, 3)
            est_poses[:, k] = bel.mean[:, : 3 * R].reshape(K, R, 3)
            for r in range(R):
                block = bel.cov[:, 3 * r : 3 * r + 3, 3 * r : 3 * r + 3]
                pose_cov[:, k, r] = to_numpy(block)
            traces[:, k] = _trace(bel.cov)

        store(0, truth, belief)

    for k in range(N):
        u = controls[:, k]
        if rng is None:
            truth = system.motion(truth, u)
        else:
            w = rng.standard_normal((K, R, 2))
            truth = system.perturbed_motion(
                truth, u, put(w if truth_noise_scale == 1 else w * truth_noise_scale)
            )
            meas_noise = put(rng.standard_normal((K, J, 2)))
        predicted = estimator.predict(belief, system, u)
        if sense[k]:
            z = system.measure_all(truth)
            if rng is not None:
                z = z + meas_noise * meas_std
            meas = Measurements(z=z, visible=system.visible(truth))
            belief = estimator.update(predicted, system, meas)
            info_gain += _trace(belief.cov) - _trace(predicted.cov)
            vis = meas.visible
            robot_seen = vis[:, is_robot_target]
            landmark_sightings += xp.sum(vis[:, is_landmark_target], axis=1)
            robot_sightings += xp.sum(robot_seen, axis=1)
            mutual_steps += xp.any(robot_seen, axis=1)
        else:
            belief = predicted
            vis = np.zeros((K, J), dtype=bool)
        min_clearance = xp.minimum(min_clearance, clearance(truth))
        if record:
            store(k + 1, truth, belief)
            visible_rec[:, k + 1] = vis

    control_sq = (controls_host[..., 1] ** 2).sum(axis=(1, 2)) * system.dt
    recording = None
    if record:
        lm = belief.mean[:, 3 * R :].reshape(K, system.n_landmarks, 2)
        pose_var = np.diagonal(pose_cov, axis1=-2, axis2=-1).copy()
        recording = Recording(true_poses, est_poses, pose_var, traces, visible_rec, lm, pose_cov)
    host = to_numpy
    return RolloutBatch(
        host(truth),
        Belief(host(belief.mean), host(belief.cov)),
        host(landmark_sightings),
        host(robot_sightings),
        host(mutual_steps),
        host(info_gain),
        control_sq,
        host(min_clearance),
        N,
        int(sense.sum()),
        recording,
    )


def check_backend(system: System, estimator: Estimator, backend: str) -> None:
    """Raise a ``ValueError`` naming ``backend`` unless ``backend`` can run ``estimator`` on
    ``system`` (``"auto"`` and ``"numpy"`` run every estimator).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    if backend == "numba" and not kernel_applies(system, estimator):
        raise ValueError(
            f"backend: 'numba' has a kernel only for exactly EKF / JosephEKF with "
            f"structured=True and UKF with local=True, on the built-in System; got "
            f"{estimator!r}"
        )
    if backend == "torch" and not torch_applies(system, estimator):
        raise ValueError(
            f"backend: 'torch' runs estimators written on the array API (class attribute "
            f"array_api = True: EKF, JosephEKF, UKF, JosephUKF) on a System that is too; got "
            f"{estimator!r} on {type(system).__name__}; use backend=numpy or auto"
        )


def torch_applies(system: System, estimator: Estimator) -> bool:
    """Whether ``backend="torch"`` can run ``estimator`` on ``system``: both declare that they
    are written on the array API (``array_api = True``), so the reference code itself runs on
    torch tensors -- a plug-in opts in the same way.
    """
    return bool(getattr(estimator, "array_api", False) and getattr(system, "array_api", False))


def check_device(backend: str, device: object) -> str:
    """The validated ``device`` for ``backend``; ``ValueError`` naming ``device`` (or
    ``backend`` when torch is missing). numpy and numba compute on the CPU; torch on any device
    it knows, a CUDA one only where CUDA is available (never a silent fall-back to the CPU).
    """
    if not isinstance(device, str) or not device:
        raise ValueError(f"device: expected a device name such as 'cpu' or 'cuda', got {device!r}")
    if backend != "torch":
        if device != "cpu":
            raise ValueError(
                f"device: {device!r} needs backend=torch (backend {backend!r} "
                "computes on the CPU); got device={device!r}"
            )
        return device
    try:
        import torch  # noqa: F401  (torch_device imports it; here: the error that names backend)
    except ImportError as exc:
        raise ValueError(
            "backend: 'torch' needs torch (pip install torch==2.13.0, or the project's torch extra)"
        ) from exc
    return torch_device(device, "device")


def kernel_applies(system: System, estimator: Estimator) -> bool:
    """Whether the compiled kernel reproduces ``estimator`` on ``system`` (exact types only)."""
    if type(system) is not System or not system.has_structure:
        return False
    if type(estimator) is UKF:
        return estimator.local
    return (
        isinstance(estimator, (EKF, JosephEKF))
        and type(estimator) in _KERNELS
        and estimator.structured
    )


def estimation_error(system: System, truth: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """``truth - mean`` with the heading components wrapped: ``(K, n)``."""
    err = truth - mean
    err[:, system.angle_indices] = wrap_angle(err[:, system.angle_indices])
    return err


def nees(system: System, truth: np.ndarray, belief: Belief) -> np.ndarray:
    """Normalised estimation error squared ``e^T P^-1 e`` of the full state: ``(K,)``."""
    err = estimation_error(system, truth, belief.mean)
    return np.einsum("ki,ki->k", err, np.linalg.solve(belief.cov, err[..., None])[..., 0])


def nominal_poses(system: System, x0: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Noise-free robot poses along K control sequences, no estimator: ``(K, N+1, R, 3)``."""
    K, N = controls.shape[:2]
    R = system.n_robots
    x = np.tile(np.asarray(x0, float)[: 3 * R], (K, 1))
    robots_only = dataclasses.replace(system, landmarks=np.zeros((0, 2)))
    poses = np.empty((K, N + 1, R, 3))
    poses[:, 0] = x.reshape(K, R, 3)
    for k in range(N):
        x = robots_only.motion(x, controls[:, k])
        poses[:, k + 1] = x.reshape(K, R, 3)
    return poses
