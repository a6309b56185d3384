# Cross-entropy with elite memory and a stopping rule that cannot fire early (the default CE;
# optimizers/cem.py). The paper's plain cross-entropy is optimizer=cem_paper.
_target_: activeslam.optimizers.cem.CrossEntropy
population: 30         # K samples per iteration (paper-silent; history: docs/decisions.md)
rho: 0.3               # elite fraction: 9 elites of 30 (never fewer than 2)
max_iterations: 100    # 3000 rollouts at K = 30
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null  # budget in seconds (null: no limit)
mean_smoothing: 0.9    # mu <- a mu_fit + (1 - a) mu (the paper's ref. [1])
std_smoothing: 0.3     # C <- b C_fit + (1 - b) C: slower than paper CE's 0.5 (elite memory)
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative improvement of the best-so-far that counts as progress
patience: 3            # stop after this many iterations without progress ...
converge_std_ratio: 0.2  # ... and only once sqrt(trace C) is below 0.2 of its initial value
stall_on: best         # the best-so-far, not the noisy elite threshold gamma
keep_elites: 9         # best plans seen so far joining each elite selection (= the elite count)
population_decay: 1.0  # iCEM's schedule K_i = max(K/4, K d^-i); 1: fixed population
covariance: diagonal   # independent stds along the start covariance's principal axes (or full)
restarts:              # the budget split across starts (optimizers/runner.py; null: one start)
  starts: 1            # planned starts from init_mean at the full start spread
  screen: 100          # plans screened around the best before a restart on stall
  screen_scales: 5     # ... at spreads init_std * 3^-j, j = 0..4
  restart_on_stall: true   # end a start that stalls (or converges) with budget left, and restart
  stall_iterations: 10 # stalled: this many iterations in a row without a new best plan ...
  stall_fraction: 0.6  # ... or this share of the start's iterations, if longer
