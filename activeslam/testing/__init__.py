"""Checks shipped with the package, for a user's own plug-ins as for the built-in ones.

``check_optimizer(opt)`` runs an optimizer through the behaviour every optimizer must show,
including a floor check against ``random`` on a real planning problem
(:mod:`activeslam.testing.optimizers`); ``check_estimator(est)`` and ``check_cost(cost)`` do
the same for estimators (:mod:`activeslam.testing.estimators`) and costs
(:mod:`activeslam.testing.costs`). Call them from your own tests::

    from activeslam.testing import check_optimizer

    def test_my_sampler():
        check_optimizer(MySampler(population=20))
"""

from activeslam.testing.costs import check_cost
from activeslam.testing.estimators import check_estimator
from activeslam.testing.optimizers import check_floor, check_optimizer

__all__ = ["check_cost", "check_estimator", "check_floor", "check_optimizer"]
