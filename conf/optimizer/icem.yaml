# iCEM (Pinneri et al., CoRL 2020): cross-entropy with colored sampling noise along the plan's
# time axis and a shifted warm start (optimizers/icem.py). Its values are the paper's and
# mbrl-lib's ICEMOptimizer's unless said otherwise; with beta: 0 it is cem with these settings.
_target_: activeslam.optimizers.icem.ICem
beta: 2.0              # noise spectrum 1/f^beta: iCEM's default exponent (0: white, cem's draws)
warm_shift: 1          # a warm start's points move on by one segment (iCEM's shifted elites)
population: 100        # K samples in the first iteration (iCEM's populations: 100-300; 100 so
                       # that 1000 rollouts allow a dozen refits)
rho: 0.1               # elite fraction: 10 elites (iCEM's and mbrl-lib's elite_ratio 0.1)
population_decay: 1.25 # iCEM's gamma: K_i = max(K/4, K 1.25^-i)
keep_elites: 3         # best plans carried into each elite selection: iCEM's xi = 0.3 of 10
max_iterations: 100    # the runner's iteration limit; the rollout budget binds first
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null  # budget in seconds (null: no limit)
mean_smoothing: 0.9    # mu <- a mu_fit + (1 - a) mu: iCEM's momentum alpha = 0.1
std_smoothing: 0.3     # C <- b C_fit + (1 - b) C: cem's, not iCEM's 0.9 (docs/decisions.md)
std_floor: 1.0e-3      # fraction of the initial std (cem's)
tol: 1.0e-3            # relative improvement of the best-so-far that counts as progress (cem's)
patience: 3            # stop after this many iterations without progress ... (cem's)
converge_std_ratio: 0.2  # ... and only once sqrt(trace C) is below 0.2 of its initial value
stall_on: best         # the best-so-far, not the noisy elite threshold gamma (cem's)
covariance: diagonal   # independent stds along the start covariance's principal axes (iCEM's)
restarts:              # the runner's restarts, as cem's (optimizers/runner.py; null: one start)
  starts: 1            # planned starts from the start distribution
  screen: 100          # plans screened around the best before a restart on stall
  screen_scales: 5     # ... at spreads 3^-j, j = 0..4
  restart_on_stall: true   # end a start that stalls (or converges) with budget left, and restart
  stall_iterations: 10 # stalled: this many iterations in a row without a new best plan ...
  stall_fraction: 0.6  # ... or this share of the start's iterations, if longer
