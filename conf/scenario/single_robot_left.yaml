# Paper Fig. 1, a second layout (issue 21 item 3): single_robot with the start arc bowing LEFT,
# toward the line of landmarks, instead of away from it. Why: in single_robot the w_trace = 0
# plan is posed to miss the line (its arc passes 2.87-3.28 m from it, beyond the 2.5 m range),
# so "more sightings with the trace term" holds by the layout. Here the least-turning plan
# itself passes the line: heading atan2(14, 5) + beta = 1.2278 + 0.4985 = 1.7263 rad and
# initial_omega = -2 beta / T = -0.01994 rad/s, the mirror image of single_robot's arc, 1.37-1.78
# m left of the segment at the five line landmarks (1.5 m left of it): within 0.3 m of each.
# The trace term can then only add what a plan that already sees the line leaves to gain.
defaults:
  - single_robot
  - _self_
name: single_robot_left
description: "One robot to [5, 14], its least-turning arc along the line of landmarks (Fig. 1, second layout)"
robots:
  - {start: [0.0, 0.0, 1.7263], target: [5.0, 14.0], speed: 0.31, initial_omega: -0.01994}
