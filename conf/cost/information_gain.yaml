# The paper's discussion: goal + w_info sum_k [trace(Sigma_k|k) - trace(Sigma_k|k-1)] + control.
_target_: activeslam.costs.InformationGain
w_info: 1.0e5         # same scale as terminal_trace's w_trace, so the two are comparable
control_weight: 10.0  # as in terminal_trace
goal_weight: 1.0
