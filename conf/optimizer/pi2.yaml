# PI² black-box search (Theodorou, Buchli & Schaal 2010, the paper's ref. [9]; PI^BB / PI²-CMA of
# Stulp & Sigaud 2012). Weights exp(-h (L - min L) / (max L - min L)), weighted mean update.
_target_: activeslam.optimizers.pi2.PI2
population: 30         # K samples per iteration (full adapt needs K well above the plan dimension)
h: 20.0                # eliteness: best/worst weight ratio exp(h); larger is greedier. The weights
                       # normalise by the batch's cost range, and at the start spread a few draws
                       # cost 10x the rest: at h = 10 the typical draws then weigh nearly alike
                       # and the mean hardly moves (PI2 stalled at the start plan on fig9)
exploration: adapt     # adapt: weighted covariance refit (PI²-CMA); decay: C <- decay * C (PI^BB)
decay: 0.93            # per-iteration factor on the covariance, exploration=decay only; tuned
                       # with population=20 h=20 patience=20 (decay is tied to the iteration count)
max_iterations: 100    # 3000 rollouts at K = 30, CE's default compute (100 x 30)
max_rollouts: null     # budget in rollouts (null: no limit); set it for equal-compute comparisons
max_wall_time_s: null
mean_smoothing: 0.9    # mu <- a mu_new + (1 - a) mu
std_smoothing: 0.5     # adapt's learning rate: C <- b C_fit + (1 - b) C (unused by decay); the refit
                       # is around the sampling mean (PI2-CMA), which keeps the spread wide, so
                       # the faster rate (0.3 left it at the start spread for 20 iterations)
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative improvement that counts as progress
patience: 10           # stop after this many iterations without progress in the best-so-far ...
converge_std_ratio: 0.2  # ... and only once sqrt(trace C) is below 0.2 of its initial value
stall_on: best         # the best-so-far, not the noisy weighted mean cost
keep_elites: 15        # the best plans seen so far join each iteration's weighting (elite memory):
                       # half a batch, so the best draws of the wide first batches (which random
                       # search lives on) keep pulling the mean
population_decay: 1.0  # iCEM's schedule K_i = max(K/4, K d^-i); 1: fixed population
covariance: full       # full or diagonal refit (adapt only; decay keeps the initial diagonal shape)
restarts:              # the budget split across starts (optimizers/multistart.py; null: one start)
  starts: 1            # planned starts from init_mean at the full start spread. One: in the
                       # end-point chart (Scenario.endpoint_chart) a start at that spread finds
                       # the better basins itself, and a second planned start spent ~300 of 1000
                       # rollouts relearning the spread the first had already narrowed (2 were
                       # right before the chart, when a start was a lottery on a distant basin)
  screen: 100          # plans screened around the best before a restart on stall (10% of a
                       # 1000-rollout budget); it begins at the best of them and the centre
  screen_scales: 5     # ... drawn at spreads init_std * 3^-j, j = 0..4 (1 down to 1/81), the
                       # start taking the largest spread among the best draws: init_std is a
                       # guess at the basin's size, the screen measures which scale pays
  restart_on_stall: true   # a start that stalls (or converges) with budget left is ended and
                           # the search restarts from a screen (same spreads) around the best
  stall_iterations: 10 # ... stalled: 10 iterations in a row without a new best plan (300
                       # rollouts at K = 30). The full-spread first start can take several
                       # batches to find its first better plan while it moves towards a
                       # distant basin (on single_robot 8 cut 2 of 10 dev-seed pi2 runs short);
                       # ten without one means the spread does not fit the basin ...
  stall_fraction: 0.6  # ... or 0.6 of the iterations the start's share allows, if longer (at
                       # 1000 rollouts, 500 per start: the same 10; at the YAML's own 100
                       # iterations, 30): a larger budget affords a longer way to a far basin
