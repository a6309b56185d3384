# @package _global_
# The paper's scale (the default): every scenario as its YAML gives it (dt = 0.05, the paper's
# horizons) and the evaluation's full Monte Carlo runs. Nothing to change.
