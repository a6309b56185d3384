# A user's plug-in: adaptive random search (examples/plugins/random_search.py).
# Use it with: python -m activeslam --config-dir examples/plugins optimizer=random_search
_target_: random_search.RandomSearch
population: 20
step: 1.0          # initial step in the standardized space (1: the start distribution)
grow: 1.5          # step factor after an improving iteration
shrink: 0.7        # step factor after a failed one
min_step: 1.0e-6   # stop below this step
max_iterations: 100
max_rollouts: null
max_wall_time_s: null
