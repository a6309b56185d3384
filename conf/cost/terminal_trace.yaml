# The paper's cost (section VI-A): sum_r ||p*_r - p_r(T)||^2 + w_trace trace(Sigma_T) + 1/2 R omega^2 dt
_target_: activeslam.costs.TerminalTrace
w_trace: 1.0e5        # the paper's w_Sigma (Fig. 1 compares 0 and 1e5)
control_weight: 10.0  # R; the paper leaves it open. 10 makes the w_trace = 0 plan the least-turning
                      # path to the goal (Fig. 1, blue) and is negligible next to w_trace * trace
goal_weight: 1.0
