"""Plan optimizers (installed as ``activeslam.optimizers``): they search a planning problem.

Samplers: :mod:`~activeslam.optimizers.cem` (cross-entropy, the paper's section III, eqs. 8-9),
:mod:`~activeslam.optimizers.pi2` (PI², the paper's ref. [9]),
:mod:`~activeslam.optimizers.icem` (iCEM: colored noise, shifted warm start),
:mod:`~activeslam.optimizers.random_draws` (the best of N draws, the floor). Gradient methods on
the smoothed rollout: :mod:`~activeslam.optimizers.casadi_opt` (IPOPT),
:mod:`~activeslam.optimizers.scp` (sequential convex programming),
:mod:`~activeslam.optimizers.torch_adam` (batched Adam). The one runner (loop, budget, history,
restarts) for both kinds: :mod:`~activeslam.optimizers.runner`; stages on one budget:
:mod:`~activeslam.optimizers.chain`; the budget and the result:
:mod:`~activeslam.optimizers.budget`; :mod:`~activeslam.optimizers.cmaes` (CMA-ES, pycma).
"""
