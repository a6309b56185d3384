"""``check_estimator``: the behaviour every estimator must show, built-in or a user's.

Each check fails with an ``AssertionError`` naming it:

* ``linear_exact`` (``exact=True``): on a random linear-Gaussian model
  (:class:`~activeslam.testing.linear_model.LinearGaussianModel`) the filter reproduces the
  Kalman filter (:func:`~activeslam.testing.linear_model.kalman_filter`, an independent
  information-form reference) to a relative error of 1e-10. A filter that is not a Kalman
  filter on linear models (one that inflates its covariance, say) passes ``exact=False``;
* ``symmetric_psd``: along the paper's two-robot model (``scenario=two_robot_meet``, its whole
  horizon, with sightings of landmarks and of the other robot), every covariance is symmetric
  and positive semi-definite;
* ``batch``: a batch of beliefs gives what each belief gives alone (1e-12);
* ``no_mutation``: ``predict`` and ``update`` leave their inputs unchanged and return arrays
  that do not alias them.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from activeslam.core.types import Belief, Measurements
from activeslam.testing.linear_model import LinearGaussianModel, kalman_filter

__all__ = ["check_estimator", "check_linear_exact", "relative_error"]


def relative_error(a: Any, b: Any) -> float:
    """Largest ``|a - b|`` over the finite entries of ``b``, relative to its largest entry; the two
    must be finite at the same places (what the backend tests compare against the reference).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    fin = np.isfinite(b)
    assert np.array_equal(fin, np.isfinite(a))
    if not fin.any():
        return 0.0
    return float(np.max(np.abs(a[fin] - b[fin])) / max(np.max(np.abs(b[fin])), 1e-300))


def _fail(name: str, message: str) -> AssertionError:
    return AssertionError(f"check_estimator: {name}: {message}")


def _linear_case(seed: int = 0, K: int = 3, T: int = 20, n: int = 5, p: int = 2, J: int = 3):
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.15 * rng.standard_normal((n, n))
    G = 0.3 * rng.standard_normal((n, n))
    R = np.empty((J, 2, 2))
    for j in range(J):
        M = 0.4 * rng.standard_normal((2, 2))
        R[j] = M @ M.T + 0.05 * np.eye(2)
    model = LinearGaussianModel(
        A,
        rng.standard_normal((n, p)),
        G @ G.T + 0.01 * np.eye(n),
        rng.standard_normal((J, 2, n)),
        R,
    )
    covs = np.empty((K, n, n))
    for k in range(K):
        M = rng.standard_normal((n, n))
        covs[k] = M @ M.T / n + 0.1 * np.eye(n)
    prior = Belief.checked(rng.standard_normal((K, n)), covs)
    u = rng.standard_normal((T, K, p))
    z = 3.0 * rng.standard_normal((T, K, J, 2))
    visible = rng.random((T, K, J)) < 0.5
    return model, prior, u, z, visible


def _two_robot_case(
    steps: int = 10**9,
) -> tuple[Any, Belief, list[NDArray[np.float64]], list[Measurements]]:
    """Beliefs, controls and noise-free measurements along the two-robot model's start plan
    and two perturbed plans.
    """
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from activeslam.experiments.registry import CONF_DIR
    from activeslam.model.scenario import Scenario

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["scenario=two_robot_meet", "profile=reduced"])
    scenario = Scenario.from_dict(
        cast(dict[str, Any], OmegaConf.to_container(cfg.scenario, resolve=True))
    )
    system = scenario.system
    mean, std = scenario.initial_distribution()
    rng = np.random.default_rng(0)
    thetas = mean + 0.3 * std * np.vstack(
        [np.zeros(mean.size), rng.standard_normal((2, mean.size))]
    )
    controls = scenario.controls_map().controls(np.clip(thetas, *scenario.plan_bounds()))
    x = np.tile(scenario.true_initial_state(), (3, 1))
    prior = Belief.checked(x.copy(), np.tile(scenario.prior_cov(), (3, 1, 1)))
    us, meas = [], []
    for t in range(min(steps, controls.shape[1])):
        u = controls[:, t]
        x = system.motion(x, u)
        us.append(u)
        meas.append(system.sample_measurements(x, None))
    return system, prior, us, meas


def check_linear_exact(estimator: Any, seed: int = 0) -> None:
    """The ``linear_exact`` check alone: the Kalman filter, to 1e-10, on a random
    linear-Gaussian model (``seed`` picks it).
    """
    model, prior, u, z, visible = _linear_case(seed)
    belief, means, covs = prior, [], []
    for t in range(u.shape[0]):
        belief = estimator.step(belief, model, u[t], Measurements(z[t], visible[t]))
        means.append(belief.mean)
        covs.append(belief.cov)
    for k in range(prior.K):
        ref_m, ref_P = kalman_filter(
            model, prior.mean[k], prior.cov[k], u[:, k], z[:, k], visible[:, k]
        )
        err = max(
            relative_error(np.array(means)[:, k], ref_m),
            relative_error(np.array(covs)[:, k], ref_P),
        )
        if err > 1e-10:
            raise _fail(
                "linear_exact",
                f"relative error {err:.2e} against the Kalman "
                "filter on a linear-Gaussian model (expected <= 1e-10)",
            )


def check_estimator(estimator: Any, exact: bool = True) -> None:
    """Run every check of the module docstring on ``estimator``."""
    if exact:
        check_linear_exact(estimator)
    system, prior, us, meas = _two_robot_case()
    before = estimator.predict(prior, system, us[0])
    snapshot = [a.copy() for a in (before.mean, before.cov, us[1], meas[0].z, meas[0].visible)]
    outs = [estimator.predict(before, system, us[1]), estimator.update(before, system, meas[0])]
    after = (before.mean, before.cov, us[1], meas[0].z, meas[0].visible)
    if not all(np.array_equal(a, b) for a, b in zip(snapshot, after, strict=True)):
        raise _fail("no_mutation", "predict or update changed its inputs")
    for out in outs:
        out.mean[...] = -1.0
        out.cov[...] = -1.0
    if not (np.array_equal(snapshot[0], before.mean) and np.array_equal(snapshot[1], before.cov)):
        raise _fail("no_mutation", "an output aliases an input (writing it changed the input)")
    belief, seen = prior, 0
    for u, m in zip(us, meas, strict=True):
        belief = estimator.step(belief, system, u, m)
        seen += int(m.visible.sum())
        P = belief.cov
        asym = float(np.max(np.abs(P - np.swapaxes(P, 1, 2))))
        low = float(np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, 1, 2))).min())
        if asym > 1e-12 * max(1.0, float(np.abs(P).max())) or low < -1e-10:
            raise _fail(
                "symmetric_psd", f"covariance asymmetry {asym:.2e}, smallest eigenvalue {low:.2e}"
            )
    if seen == 0:
        raise _fail("symmetric_psd", "the case took no sighting: nothing was checked")
    alone = prior[[1]]
    for u, m in zip(us, meas, strict=True):
        alone = estimator.step(alone, system, u[[1]], m[[1]])
    err = max(
        relative_error(alone.mean, belief.mean[[1]]), relative_error(alone.cov, belief.cov[[1]])
    )
    if err > 1e-12:
        raise _fail("batch", f"a belief run alone differs from the batch by {err:.2e}")
