# Kitchen scene (affordance_ros.sim.scenes.generate_kitchen): a counter run along
# a back wall (fridge | base units with drawers and doors | tall unit), wall
# cabinets above the base units, a table. Procedural: `seed` picks unit widths,
# unit kinds, drawer counts, hinge sides, handle kinds (bar / knob) and sizes.
# World frame: z up; the robot starts at robot_start facing +x, towards the wall.
# Lengths in metres, masses in kg, angles in radians. Layout: docs/simulation.md.
name: kitchen
type: kitchen
seed: 0

robot_start:                 # x, y, yaw per robot
  armar3: [0.3, 0.0, 0.0]
  armar4: [0.3, 0.0, 0.0]

room:
  floor_size: [8.0, 8.0]
  wall_x: 2.6                # front face of the back wall
  wall_height: 2.5
  wall_width: 6.0

counter:
  y_left: 1.9                # +y end of the run (the fridge's outer side)
  units: 5                   # base units between the fridge and the tall unit
  widths: [0.4, 0.5, 0.6]
  gap: 0.0
  depth: 0.6
  deep_units: [3]            # these units are deep_depth deep: their wall cabinets are out of reach ("too deep")
  deep_depth: 0.95
  height: 0.86               # carcass top; the countertop goes on top of it
  top_thickness: 0.04
  top_overhang: 0.02
  plinth: 0.1                # toe kick (recessed 6 cm)
  unit_kinds: {drawers: 0.5, door: 0.25, drawer_door: 0.25}   # random kind weights
  forced_kinds: {0: drawers} # unit index -> kind (unit 0 always has a drawer near the floor)
  drawer_count: [3, 4]       # drawers per drawer unit (inclusive range)
  drawer_handle_from_top: 0.05
  door_handle_from_top: 0.08
  top_drawer_height: 0.18

wall_cabinets:
  enabled: true
  bottom: 1.45
  height: 0.7
  depth: 0.35
  handle_inset: 0.06         # handle this far from the door's bottom (or top) edge
  top_handle_probability: 0.35   # handle at the top edge (about 2.09 m: too high for ARMAR-III)

tall_unit:
  width: 0.6
  depth: 0.6
  height: 2.1
  split: 1.0                 # low door below, high door above
  low_handle: 0.15           # near the floor: too low
  high_handle: 1.98          # too high

fridge:
  width: 0.7
  depth: 0.7
  height: 1.85
  split: 0.8
  freezer_handle: 0.6        # vertical bar centre heights
  fridge_handle: 1.25
  door_mass: 5.0

table:
  size: [1.2, 0.8]
  height: 0.75
  top_thickness: 0.04
  leg: 0.06
  center: [1.2, -2.6]
  yaw: 0.0

handles:
  bar_radius: [0.010, 0.014]     # uniform range
  bar_length: [0.14, 0.30]       # capped by the front's size
  standoff: 0.05                 # bar axis to the front surface (room for the fingers behind the bar)
  stem_radius: 0.006
  knob_probability: 0.2          # drawers / doors get a knob (sphere) instead of a bar
  knob_radius: [0.018, 0.024]
  knob_standoff: 0.035

physics:
  front_thickness: 0.02
  gap: 0.003                     # between neighbouring fronts
  drawer_travel: 0.7             # fraction of the unit depth a drawer can be pulled out
  drawer_mass: 2.0
  drawer_friction: 3.0           # N (dry friction of the drawer slide)
  door_mass: 3.0
  door_friction: 0.5             # N m
  door_open: 1.6                 # rad, door joint upper limit
  handle_edge_offset: 0.06       # vertical bars this far from a door's free edge
