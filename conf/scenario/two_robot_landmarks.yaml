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
  # the paths cross near (-2.4, 7.4): the robots can meet and see each other there (Fig. 9).
  # Headings point at the targets; path 22.5 m against 21.1 m and 18.3 m distances.
  - {start: [3.0, 0.0, 2.2048], target: [-9.5, 17.0], speed: 0.3, initial_omega: 0.0}
  - {start: [-1.0, 0.0, 1.7628], target: [-4.5, 18.0], speed: 0.3, initial_omega: 0.0}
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
