# CMA-ES through pycma (optimizers/cmaes.py), on the standardized space.
_target_: activeslam.optimizers.cmaes.CMAES
population: null       # lambda per iteration; null: pycma's 4 + 3 ln(m)
sigma0: 1.0            # initial step size: the start distribution N(0, I) of every sampler
max_iterations: 250    # about 3000 rollouts at lambda = 12, as cem's 100 x 30
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null
restarts: null         # the runner's restart policy (a restarts: block as in cem.yaml); null: one start
