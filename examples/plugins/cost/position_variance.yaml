# A protocol-only plug-in cost (examples/plugins/position_variance.py): goal + w_position
# sum_r (var x_r + var y_r) at T + control. No symbolic form: casadi and scp refuse it.
_target_: position_variance.PositionVariance
w_position: 1.0e5     # same scale as terminal_trace's w_trace (a part of the same trace)
control_weight: 10.0  # as in terminal_trace
