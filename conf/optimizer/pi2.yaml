# PI² black-box search (Theodorou, Buchli & Schaal 2010, the paper's ref. [9]; PI^BB / PI²-CMA of
# Stulp & Sigaud 2012). Weights exp(-h (L - min L) / (max L - min L)), weighted mean update.
_target_: activeslam.optimizers.pi2.PI2
population: 30         # K samples per iteration (full adapt needs K well above the plan dimension)
h: 20.0                # eliteness: best/worst weight ratio exp(h) (literature: 10; see decisions.md)
exploration: adapt     # adapt: weighted covariance refit (PI²-CMA); decay: C <- decay * C (PI^BB)
decay: 0.93            # per-iteration factor on the covariance, exploration=decay only
max_iterations: 100    # 3000 rollouts at K = 30, CE's default compute (100 x 30)
max_rollouts: null     # budget in rollouts (null: no limit); set it for equal-compute comparisons
max_wall_time_s: null  # budget in seconds (null: no limit)
mean_smoothing: 0.9    # mu <- a mu_new + (1 - a) mu
std_smoothing: 0.5     # adapt's learning rate: C <- b C_fit + (1 - b) C (unused by decay)
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative improvement that counts as progress
patience: 10           # stop after this many iterations without progress in the best-so-far ...
converge_std_ratio: 0.2  # ... and only once sqrt(trace C) is below 0.2 of its initial value
stall_on: best         # the best-so-far, not the noisy weighted mean cost
keep_elites: 15        # best plans seen so far joining each weighting (elite memory): half a batch
population_decay: 1.0  # iCEM's schedule K_i = max(K/4, K d^-i); 1: fixed population
covariance: full       # full or diagonal refit (adapt only; decay keeps the initial diagonal shape)
restarts:              # the budget split across starts (optimizers/runner.py; null: one start)
  starts: 1            # planned starts from init_mean at the full start spread
  screen: 100          # plans screened around the best before a restart on stall
  screen_scales: 5     # ... at spreads init_std * 3^-j, j = 0..4
  restart_on_stall: true   # end a start that stalls (or converges) with budget left, and restart
  stall_iterations: 10 # stalled: this many iterations in a row without a new best plan ...
  stall_fraction: 0.6  # ... or this share of the start's iterations, if longer
