"""Belief rollouts: a filter run along K sampled plans (the inner loop of every cost).

:mod:`~activeslam.rollout.simulate` (the numpy / torch reference: eq. 11's prediction and
eq. 12's update at every sensor tick), :mod:`~activeslam.rollout.kernel` (the compiled numba
fast path of the same equations), :mod:`~activeslam.rollout.smoothed` (the smoothed rollout the
gradient planners differentiate) and :mod:`~activeslam.rollout.batch` (the
:class:`~activeslam.rollout.batch.RolloutBatch` every backend returns).
"""
