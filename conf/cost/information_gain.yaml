# The paper's discussion: goal + w_info sum_k [trace(Sigma_k|k) - trace(Sigma_k|k-1)] + control.
# Rule of studies/paper/weights.py: w_info = w_trace, since trace(Sigma_T) = trace(Sigma_0) +
# prediction growth + information gain: with equal weights the two costs differ only in the
# growth term, on the same scale. Values for the default scenario (single_robot); the paper
# study's cost comparison sets w_info to each preset's w_trace (studies/paper/experiments.py,
# retarget), so every scenario runs at its own rule value.
_target_: activeslam.planning.costs.InformationGain
w_info: 8.25          # = w_trace = D_REF^2 / trace_init(single_robot) = 0.25 / 0.0303
control_weight: 0.633 # as in terminal_trace
goal_weight: 1.0
