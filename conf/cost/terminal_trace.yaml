# The paper's cost (section VI-A): sum_r ||p*_r - p_r(T)||^2 + w_trace trace(Sigma_T) + 1/2 R omega^2 dt
_target_: activeslam.costs.TerminalTrace
w_trace: 1.0e5        # the paper's w_Sigma (Fig. 1 compares 0 and 1e5)
control_weight: 0.0   # R; the paper's q(x) = 0 and leaves R unspecified: off by default
goal_weight: 1.0
