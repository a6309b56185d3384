# Paper, section VI-B, Figs. 8-10: targets p1* = [-9.5, 17] and p2* = [-4.5, 18] through a
# landmark-rich field; 1500 steps, V = 0.3 and more segments than the paper's 6 (it says "a
# higher number"; we use 8). Starts and the landmark layout are ours:
name: two_robot_landmarks
description: "Two robots to [-9.5, 17] and [-4.5, 18] through landmarks (paper Figs. 8-10)"
dt: 0.05
duration_s: 75        # 1500 steps at dt = 0.05 (paper)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 8
robots:
  # Robot 1 starts on the right and goes to the left target, robot 2 the other way round, so
  # the straight start-target segments cross near (-2.4, 7.4).
  # Each robot starts on the least-turning arc to its target (the rule of single_robot.yaml):
  # path V*T = 22.5 m against a distance D, so the arc's half-angle beta solves
  # beta / sin(beta) = V*T / D; the start heading is turned by beta from the target direction
  # and initial_omega = 2 beta / T (T = 75 s) turns it back. The initial mean plan (zero
  # accelerations) is then that arc, the w_trace = 0 optimum, which reaches the target; the
  # side of each bow is chosen below, so no coin flip decides what the w_trace = 0 plan sees.
  # Robot 1 (D = 21.10 m, beta = 0.6166): heading atan2(17, -12.5) + beta = 2.2048 + 0.6166 =
  # 2.8215, omega -0.016444 rad/s, bowing 3.4 m to the left (south-west) of its segment.
  # Robot 2 (D = 18.34 m, beta = 1.0851): heading 1.7628 - 1.0851 = 0.6777, omega +0.028937,
  # bowing 5.5 m to the right (east). Of the four side choices this one keeps the robots in
  # sight least (41 of 300 sensor ticks, noise-free) with a high terminal trace (0.0175,
  # against 0.0056-0.026 for the others): the w_trace = 0 plan meets little, and the trace term
  # has a reason to bring the robots together and past the landmarks (Fig. 9 against Fig. 8).
  - {start: [3.0, 0.0, 2.8215], target: [-9.5, 17.0], speed: 0.3, initial_omega: -0.016444}
  - {start: [-1.0, 0.0, 0.6777], target: [-4.5, 18.0], speed: 0.3, initial_omega: 0.028937}
landmarks:
  # two early along robot 1's way (on the right): it sees landmarks first, robot 2 none
  - [2.2, 3.0]
  - [0.3, 5.2]
  # one off robot 2's way on the left, reachable with a detour
  - [-5.0, 4.0]
  # the middle of the field, around where the paths cross
  - [-6.5, 11.0]
  - [-2.0, 12.5]
  # near the targets: seen late, by both robots once they are close to each other
  - [-7.0, 15.0]
  - [-3.0, 16.0]
  - [-8.5, 18.5]
  - [-6.0, 18.8]
sensing_range: 2.5        # m, as in single_robot (all scenarios share the sensor and noise)
wheel_base: 0.5           # m, the paper's alpha
wheel_noise_density: 1.1180340e-3  # m/sqrt(s), as in single_robot (0.005 m/s per step at dt 0.05)
sensor_rate: 4.0                # Hz, as in single_robot
measurement_noise_std: 0.0089443  # m per axis, as in single_robot (0.02 * sqrt(4 / 20))
prior:
  robot_pose_std: [0.01, 0.01, 0.005]   # as in single_robot
  landmark_std: 0.05                    # as in single_robot
robot_sensing: true       # robots measure each other (eqs. 25-26)
obstacles: []
safety_margin: 0.0
min_duration: 0.5
acceleration_bounds: [-0.05, 0.05]
duration_init_std: 2.0
acceleration_init_std: 0.005     # as in single_robot
endpoint_init_std: 0.5          # m, the weight rule's D_REF: the samplers' start distribution is shaped so
                                 # that no direction moves an end point by more (first order;
                                 # Scenario.initial_covariance; the same rule for every scenario)
