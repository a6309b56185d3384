# Cross-entropy with elite memory and a stopping rule that cannot fire early (the default CE;
# optimizers/cem.py). The paper's plain cross-entropy is optimizer=cem_paper.
_target_: activeslam.optimizers.cem.CrossEntropy
population: 30         # K samples per iteration: more, smaller iterations at a fixed budget (with
                       # the elite memory a batch need not cover the space alone)
rho: 0.3               # elite fraction: 9 elites of 30 (never fewer than 2); fewer elites of a
                       # small batch collapse the spread onto a slope (conformance quadratic)
max_iterations: 100    # 3000 rollouts at K = 30
max_rollouts: null     # budget in rollouts (null: no limit); budget.max_rollouts overrides it
max_wall_time_s: null
mean_smoothing: 0.9
std_smoothing: 0.3     # C <- b C_fit + (1 - b) C: slower than the paper's CE, as the elite
                       # memory makes the fit greedier
std_floor: 1.0e-3      # fraction of the initial std
tol: 1.0e-3            # relative improvement of the best-so-far that counts as progress
patience: 3            # stop after this many iterations without progress ...
converge_std_ratio: 0.2  # ... and only once sqrt(trace C) is below 0.2 of its initial value
stall_on: best         # the best-so-far, not the noisy elite threshold gamma
keep_elites: 9         # the best plans seen so far join each iteration's elite selection (= the
                       # elite count, so the elite set is the best of everything seen and new)
population_decay: 1.0  # iCEM's schedule K_i = max(K/4, K d^-i); 1: fixed population
covariance: diagonal   # independent stds along the start covariance's principal axes (the start is
                       # shaped along the plans that keep the end points, Scenario.initial_covariance;
                       # a diagonal start: the parameters). full: a full refit, which fails the
                       # conformance quadratic from 9 elites in 8 dimensions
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
