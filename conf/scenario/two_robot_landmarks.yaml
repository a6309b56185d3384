# Paper, section VI-B, Figs. 8-10: targets p1* = [-9.5, 17] and p2* = [-4.5, 18] through a
# field of landmarks; 1500 steps, V = 0.3 and more segments than the paper's 6 (it says "a
# higher number"; we use 8). Starts and the landmark layout are ours:
name: two_robot_landmarks
description: "Two robots to [-9.5, 17] and [-4.5, 18] through landmarks (paper Figs. 8-10)"
dt: 0.05
duration_s: 75        # 1500 steps at dt = 0.05 (paper)
horizon_steps: null   # derived: duration_s / dt (give it only to have it checked)
segments: 8
robots:
  # Rule (Figs. 9-10: robot 1, on the right, sees landmarks first; robot 2 has seen none when the
  # robots first see each other, and that sighting cuts its bound sharply): the robots start out
  # of mutual range, 15.8 m apart, robot 1 on the right. Each starts on its least-turning arc to
  # its target (the rule of single_robot.yaml: an arc of length V*T = 22.5 m from the start
  # heading, half-angle beta with beta / sin(beta) = V*T / D, initial_omega = 2 beta / T, T =
  # 75 s), and both arcs bow to the right (east) of their chords:
  # Robot 1 (D = 22.13 m, beta = 0.3134): heading atan2(15.8, -15.5) - beta = 2.3466 - 0.3134 =
  # 2.0332, omega +0.008358 rad/s, bowing 1.75 m north-east.
  # Robot 2 (D = 18.44 m, beta = 1.0709): heading 1.3521 - 1.0709 = 0.2812, omega +0.028558,
  # bowing 5.47 m east, through empty ground towards robot 1's path.
  # The two w_trace = 0 arcs come within 2.16 m (0.34 m inside the sensing range) for 11 s only
  # (t = 38-49 s) and part again: the w_trace = 0 plan meets briefly. By then robot 2 has run
  # 38 s on odometry alone (position variance ~10x robot 1's, which sees landmarks), so that
  # first sighting removes most of robot 2's position variance (per axis about
  # P2 / (P1 + P2 + R)), the drop of Fig. 10. Staying in sight longer, or meeting earlier,
  # needs the paths bent towards each other: what only the trace term pays (Fig. 9 against
  # Fig. 8). Robot 1's start y (1.2 m) sets that closest approach; at y = 2 the arcs pass 2.87 m
  # apart and never meet, which leaves a sampling planner no slope towards a meeting.
  - {start: [6.0, 1.2, 2.0332], target: [-9.5, 17.0], speed: 0.3, initial_omega: 0.008358}
  - {start: [-8.5, 0.0, 0.2812], target: [-4.5, 18.0], speed: 0.3, initial_omega: 0.028558}
landmarks:
  # three along robot 1's early way, 1.2 m to the right (east) of its arc at t = 5, 15, 25 s
  # (robot 1 sees landmarks first); robot 2's arc passes them 8.6, 6.2 and 3.95 m away (>= 1.45 m
  # beyond the range), so robot 2 sees no landmark before it meets robot 1
  - [6.35, 3.11]
  - [4.74, 5.76]
  - [2.92, 8.26]
  # one late, 1.2 m left (south-west) of robot 1's arc at t = 60 s, 4.28 m from robot 2's arc:
  # robot 1 sees it late; robot 2 only if the robots are still together then (paper: a late
  # landmark reduces both robots' bounds once they are in proximity)
  - [-6.34, 13.69]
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
endpoint_init_std: 0.5          # m, as in single_robot
