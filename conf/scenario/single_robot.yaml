# Paper, section VI-A and Fig. 1: one robot to p* = [5, 14], V = 0.31, dt = 0.05, 1000 steps.
# The paper gives no start pose, landmark layout, sensing range, noise levels or prior; ours:
name: single_robot
description: "One robot to [5, 14] past a line of landmarks (paper Fig. 1)"
dt: 0.05            # paper; any dt <= 1/sensor_rate dividing duration_s (profile=reduced: 0.25)
duration_s: 50      # paper (1000 steps of 0.05 s)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 6         # paper, eq. (29)
robots:
  # Start at the origin heading straight at the target (atan2(14, 5) = 1.2278 rad): the path
  # length V*T = 15.5 m exceeds the 14.87 m distance by 0.63 m, which leaves room for a detour
  # of about 2 m sideways -- enough to visit the landmark line below, not enough to wander off.
  - {start: [0.0, 0.0, 1.2278], target: [5.0, 14.0], speed: 0.31, initial_omega: 0.0}
# Five landmarks on a line 2.6 m left of the straight start-target segment (at 2.5, 5, ..., 12.5 m
# along it) and one just past the target. With a 2.5 m sensing range the straight path (the
# w_trace = 0 optimum) sees only the last one, while a bow to the left sees the line: the choice
# Fig. 1 shows.
landmarks:
  - [-1.61, 3.23]
  - [-0.77, 5.58]
  - [0.07, 7.94]
  - [0.91, 10.29]
  - [1.76, 12.65]
  - [6.3, 15.6]
sensing_range: 2.5        # m; chosen with the layout above
wheel_base: 0.5           # m, the paper's alpha (a small differential-drive robot)
# Wheel-speed noise per second (white noise density, m/sqrt(s); see activeslam/system.py):
# 0.005 * sqrt(0.05) so that at the paper's dt = 0.05 one step has exactly the former per-step
# speed std of 0.005 m/s (about 1.6% of V). Any dt now gives the same noise per second.
wheel_noise_density: 1.1180340e-3   # m/sqrt(s)
# Relative-position sensor (a laser scanner, per axis) at a fixed rate, independent of dt.
# 4 Hz allows the reduced profile's dt = 0.25 (dt <= 1/sensor_rate). Rule: keep the information
# per second (rate / sigma^2) of the former 20 Hz (one per 0.05 s step) 0.02 m sensor:
# sigma = 0.02 * sqrt(4 / 20).
sensor_rate: 4.0               # Hz
measurement_noise_std: 0.0089443 # m
prior:
  robot_pose_std: [0.01, 0.01, 0.005]   # start pose well known (m, m, rad)
  landmark_std: 0.05                    # "map known with an initial uncertainty" (m)
obstacles: []
safety_margin: 0.0
robot_sensing: true
min_duration: 0.5                 # s, shortest segment (durations: fractions of the free time, box [0, 1])
acceleration_bounds: [-0.05, 0.05] # rad/s^2
duration_init_std: 2.0            # s
acceleration_init_std: 0.005      # rad/s^2: gentle initial plans (0.01 gives loops that trap the search)
