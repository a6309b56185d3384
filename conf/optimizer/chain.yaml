# Stages run in turn on one budget, each from the best plan so far (optimizers/chain.py): by
# default cross-entropy finds the basin, then IPOPT polishes its best plan.
_target_: activeslam.optimizers.chain.Chain
stages: [cem, casadi]  # conf/optimizer options (each built from its YAML), run in this order
shares: [0.5]          # the budget fraction of every stage but the last (the last: the rest)
max_iterations: null   # the chain's iteration limit (null: none; the rollouts decide)
max_rollouts: 1000     # the study's budget; budget.max_rollouts overrides it
max_wall_time_s: null  # budget in seconds (null: no limit)
restarts: null         # one pass through the stages
