# The paper's execution: plan once, then execute the plan under noise (evaluation.runs times).
mode: open_loop
replan_every_s: null
replan_rollouts: null
