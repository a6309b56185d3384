# Paper, section VI-A and Fig. 1: one robot to p* = [5, 14], V = 0.31, dt = 0.05, 1000 steps.
# The paper gives no start pose, landmark layout, sensing range, noise levels or prior; ours:
name: single_robot
description: "One robot to [5, 14] past a line of landmarks (paper Fig. 1)"
dt: 0.05            # paper; any dt <= 1/sensor_rate dividing duration_s (profile=reduced: 0.25)
duration_s: 50      # paper (1000 steps of 0.05 s)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 6         # paper, eq. (29)
robots:
  # Start at the origin, heading 0.4985 rad to the RIGHT of the target direction
  # (atan2(14, 5) - 0.4985 = 1.2278 - 0.4985 = 0.7293 rad). Why: with fixed speed and horizon the
  # path is V*T = 15.5 m long, 0.63 m more than the 14.87 m start-target distance, so every
  # goal-reaching plan must bow sideways. Heading straight at the target, the least-turning
  # (w_trace = 0) plan could bow left or right at equal cost, and chance decided whether it saw
  # the landmarks. A circular arc from this heading to the target has half-angle beta with
  # beta / sin(beta) = 15.5 / 14.87, beta = 0.4985 rad: its length is exactly V*T, it turns at a
  # constant omega = 2 beta / T = 0.020 rad/s and bows 1.89 m to the right (radius 15.55 m).
  # That arc is (close to) the w_trace = 0 optimum; a plan that passes the landmarks on the left
  # must undo the 0.5 rad early, which costs turning that only the trace term pays.
  # initial_omega = 2 beta / T = 0.01994 rad/s: the robot starts on that arc, so the initial mean
  # plan (zero accelerations) is the least-turning goal-reaching plan. The search then starts
  # from a plan that reaches the target, and the weight rule's trace_init (studies/paper/
  # weights.py) is the terminal uncertainty of the w_trace = 0 plan, not of a plan that misses
  # the target by metres.
  - {start: [0.0, 0.0, 0.7293], target: [5.0, 14.0], speed: 0.31, initial_omega: 0.01994}
# Five landmarks on a line 1.5 m LEFT of the straight start-target segment (at 4, 5.75, 7.5, 9.25
# and 11 m along it) and one just past the target (2.0 m from it, seen at the end by every plan).
# The right arc above is 1.37-1.78 m right of the segment at those points (x (D - x) / 2r), so it
# passes 2.87-3.28 m from the line, beyond the 2.5 m sensing range by >= 0.37 m (a few times the
# execution drift): the w_trace = 0 plan sees only the last landmark. Any plan that undoes the
# start heading early -- along the segment, or bowing left -- passes within 1.5 m of the line and
# sees all five: the choice Fig. 1 shows. (The line is not nearer the start or the target, where
# every goal-reaching plan is close to the segment and would see it.)
landmarks:
  - [-0.07, 4.27]
  - [0.52, 5.92]
  - [1.11, 7.57]
  - [1.70, 9.22]
  - [2.29, 10.86]
  - [6.3, 15.6]
sensing_range: 2.5        # m; chosen with the layout above
wheel_base: 0.5           # m, the paper's alpha (a small differential-drive robot)
# Wheel-speed noise per second (white noise density, m/sqrt(s); see activeslam/model/system.py):
# 0.005 * sqrt(0.05), a per-step speed std of 0.005 m/s (about 1.6% of V) at the paper's dt = 0.05.
wheel_noise_density: 1.1180340e-3   # m/sqrt(s)
# Relative-position sensor (a laser scanner, per axis) at a fixed rate, independent of dt.
# 4 Hz allows the reduced profile's dt = 0.25 (dt <= 1/sensor_rate); sigma = 0.02 * sqrt(4 / 20)
# gives the information per second (rate / sigma^2) of a 20 Hz sensor of 0.02 m.
sensor_rate: 4.0               # Hz
measurement_noise_std: 0.0089443 # m
prior:
  robot_pose_std: [0.01, 0.01, 0.005]   # start pose well known (m, m, rad)
  landmark_std: 0.05                    # "map known with an initial uncertainty" (m)
obstacles: []
safety_margin: 0.0
robot_sensing: true
min_duration: 0.5                 # s, shortest segment (durations: fractions of the free time)
acceleration_bounds: [-0.05, 0.05] # rad/s^2
duration_init_std: 2.0            # s
acceleration_init_std: 0.005      # rad/s^2: gentle start plans (0.01 gives loops that trap search)
endpoint_init_std: 0.5          # m, D_REF: largest end-point spread of the start distribution
