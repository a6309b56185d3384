"""Check that the structured EKF paths reproduce the dense reference over a long horizon.

Run from the repository root::

    python benchmarks/check_structured_vs_dense.py            # 1500 steps, two robots
    python benchmarks/check_structured_vs_dense.py --steps 300 --robots 1

Rolls the same pre-simulated scenario as ``bench_estimators.py`` (fixed seed) through the
``structured=True`` fast path and the ``structured=False`` dense reference of the EKF and the
Joseph-form EKF, and prints the largest relative Frobenius difference of the covariances (and
means) over the horizon, and the largest asymmetry of the structured covariances. Exits 1 if a
difference exceeds ``--tol`` (default 1e-12).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_estimators import build_scenario

from activeslam.estimators.ekf import EKF, JosephEKF


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest per-sample relative Frobenius difference ``|a - b| / |b|``."""
    axes = tuple(range(1, a.ndim))
    return float(np.max(np.sqrt(np.sum((a - b) ** 2, axis=axes) / np.sum(b**2, axis=axes))))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--robots", type=int, default=2)
    p.add_argument("--L", type=int, default=20)
    p.add_argument("--K", type=int, default=8)
    p.add_argument("--sightings", type=float, default=3.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tol", type=float, default=1e-12)
    p.add_argument(
        "--chunk-samples",
        type=int,
        default=None,
        help="make the fast path work in chunks of this many samples (default: its "
        "own cache-sized chunks)",
    )
    args = p.parse_args(argv)

    sc = build_scenario(args.robots, args.L, args.K, args.steps, args.sightings, args.seed)
    print(
        f"{args.robots} robots, L={args.L}, n={sc.system.n}, K={args.K}, {args.steps} steps, "
        f"{sc.mean_sightings:.2f} sightings per sample-step "
        f"({sc.mean_robot_sightings:.2f} robot-robot)"
    )
    ok = True
    for cls in (EKF, JosephEKF):
        fast, dense = cls(structured=True), cls(structured=False)
        if args.chunk_samples:
            fast.chunk_bytes = args.chunk_samples * 8 * sc.system.n**2
        bf = bd = sc.prior
        worst_cov = worst_mean = worst_asym = 0.0
        for u, z in zip(sc.controls, sc.measurements, strict=True):
            bf = fast.step(bf, sc.system, u, z)
            bd = dense.step(bd, sc.system, u, z)
            worst_cov = max(worst_cov, _rel(bf.cov, bd.cov))
            worst_mean = max(worst_mean, _rel(bf.mean, bd.mean))
            worst_asym = max(worst_asym, float(np.max(np.abs(bf.cov - np.swapaxes(bf.cov, 1, 2)))))
        final = _rel(bf.cov, bd.cov)
        passed = worst_cov <= args.tol and worst_mean <= args.tol
        ok &= passed
        print(
            f"{cls.__name__:>10}: max rel |P_s - P_d|_F = {worst_cov:.2e} (final {final:.2e}), "
            f"max rel |m_s - m_d| = {worst_mean:.2e}, max |P_s - P_s^T| = {worst_asym:.1e}  "
            f"{'ok' if passed else 'FAIL'} (tol {args.tol:g})"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
