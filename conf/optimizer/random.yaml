# Random draws: the best of N plans drawn from the initial distribution, no search
# (optimizers/random_draws.py). The floor every planner must beat at equal budget.
_target_: activeslam.optimizers.random_draws.RandomDraws
population: 100        # plans per batch (the last batch shrinks to the rollout budget left)
max_iterations: 30     # batches: 3000 rollouts at population 100, cross-entropy's default compute
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null
