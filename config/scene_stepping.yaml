# Stepping scene (affordance_ros.sim.scenes.generate_stepping) for ARMAR-4
# supportability (paper Fig. 4): a row of boards that look alike, each lying on
# a support block with an overhang towards the robot. Fixed boards are welded to
# their support (one static body); loose boards are free bodies that tip when
# pressed on the overhang, and low-friction ("slide") ones also slide when pushed
# sideways. Plus fixed platforms and a flight of steps. Procedural: `seed` picks
# which boards are loose and how. Lengths in metres, masses in kg.
name: stepping
type: stepping
seed: 0

robot_start:
  armar4: [0.0, 0.0, 0.0]
  armar3: [-0.8, 0.0, 0.0]

room:
  floor_size: [7.0, 7.0]

boards:
  count: 6
  size: [0.45, 0.30, 0.03]       # length (x, away from the robot), width (y), thickness
  support_size: [0.25, 0.26]     # x, y of the block under the board (narrower than the board)
  support_height: 0.08           # board top at 0.11 m
  overhang: 0.18                 # board reaches this far beyond the support towards the robot
  distance: 0.22                 # x of the boards' near edges
  spacing: 1.0                   # lateral distance between boards
  lateral_offset: 0.596          # y of board i = (i - (count-1)/2) * spacing + lateral_offset
  station_distance: 0.22         # robot pose for pressing a board with the LEFT foot:
  station_lateral: 0.096         #   (near edge - station_distance, board y - station_lateral), facing +x
  loose_fraction: 0.5
  loose_kinds: {tip: 0.6, slide: 0.4}
  mass: 3.0                      # loose boards
  friction: 0.8
  slide_friction: 0.25           # "slide" boards and their supports (PyBullet multiplies the two coefficients)

platforms:
  - {center: [1.5, 0.9], size: [0.8, 0.8], height: 0.11}
  - {center: [1.5, -0.9], size: [0.6, 1.0], height: 0.2}

steps:
  count: 3
  rise: 0.15
  run: 0.3
  width: 0.9
  start: [2.2, 0.0]              # foot of the flight; steps go up along +x
  yaw: 0.0
