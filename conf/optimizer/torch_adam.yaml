# experimental: does not beat random on fig1_trace or fig2_meet at 1000 rollouts (docs/decisions.md, 2026-12-25); use scp, casadi or chain
# Batched gradient planner: projected Adam from many starts at once on the problem's smoothed
# belief rollout, differentiated by torch autograd (optimizers/torch_adam.py; the rollout:
# activeslam/rollout/smoothed.py). Each start's plans are scored by the same numpy evaluation as
# every other optimizer's.
_target_: activeslam.optimizers.torch_adam.TorchAdam
starts: 1              # plans descending in parallel (one backward pass serves them all):
screen: 100            #   the best of the start plan and this many scored draws of the start
                       #   distribution, N(0, I) in the standardized space
restarts: null         # starts after one converges, each screened anew (null: until the
                       # budget is spent)
learning_rate: 0.1     # Adam's first step, in units of the start spread (1: one standard
                       # deviation of the start distribution); a first guess: a step that
                       # raises the smoothed cost is retried at half
sharpness: null        # sensing-range smoothing, 1/m (null: the problem's default, 10)
penalty: 1.0e+4        # per m^4 of squared clearance shortfall (the exact score makes such
                       # plans infeasible anyway; this only steers the descent)
score_every: 10        # score the current plans with the exact model every this many steps
tol: 1.0e-3            # converged: no start improved its smoothed objective by more than this
patience: 10           #   (relative) over this many iterations
device: cpu            # where the rollout runs: cpu or cuda (an error without CUDA)
max_iterations: 200    # budget: Adam steps (null: no limit)
max_rollouts: null     # budget in rollout-equivalents: 5 per gradient and start
                       # (casadi_tools.GRADIENT_COST), 1 per scored plan (null: no limit);
                       # budget.max_rollouts overrides it for every optimizer
max_wall_time_s: null  # budget: wall-clock seconds (null: no limit)
