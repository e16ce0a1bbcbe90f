# The affordance hierarchy (step S4 of the paper; after Kaiser et al., IROS 2016).
# A user adds an affordance by adding an entry under `affordances` with a `rule`
# over existing affordances and properties (AND, OR, NOT, parentheses; both(...)
# for bimanual rules). Names become ROS topics: /affordances/<name>/visual.
# Masses: elementary grasps give (f, 1 - f, 0) from geometry, then the visual
# certainty eta (node parameter, default 0.5) discounts them; a property with
# certainty c gives (c f, c (1 - f), 1 - c).

hand:                      # ARMAR-III hand (shared/ARMAR3.md): palm 73 mm wide,
  palm_width: 0.073        # finger bases ~40 mm along the palm, phalanges ~40 mm
  palm_length: 0.08
  finger_length: 0.08
  min_grasp_radius: 0.006  # thinner bars slip through the closed fingers
  max_grasp_radius: 0.032  # fingers must wrap at least half-way around the bar
  approach_clearance: 0.05 # where the back of the hand is, behind the contact

sampling:
  spacing: 0.025           # metres between sampled positions
  orientations: 16         # per position, about the approach axis
  bimanual:
    separations: [0.3, 0.45]   # hand distances sampled for pose pairs (shoulders are 0.464 m apart)
    position_stride: 2         # every 2nd position is a pair anchor
    orientation_stride: 2      # both hands share one of every 2nd orientation

properties:
  horizontal:
    function: horizontal
    certainty: 0.95        # plane normals are measured well
    params: {sigma: 0.1745}          # 10 deg
    description: the surface faces up (normal within ~10 deg of +z)
  vertical:
    function: vertical
    certainty: 0.95
    params: {sigma: 0.1745}
    description: the surface is upright (normal horizontal)
  large:
    function: large
    certainty: 0.9
    params: {area: 0.25, width: 0.05}
    description: more than ~0.25 m^2 of surface
  immobile:
    function: immobile
    certainty: 0.6         # vision cannot tell whether a board is fixed: validation must
    params: {area: 0.5, width: 0.1, attach_area: 1.0, attach_gap: 0.03}
    description: large, or attached to a large structure (estimated from geometry only)
  movable:
    rule: NOT immobile
    description: the opposite of immobile

pair_properties:
  span:
    function: span
    certainty: 1.0
    params: {min: 0.2, max: 0.6, width: 0.02}
    description: the two hands are a comfortable shoulder-width apart

affordances:
  g_platform:
    elementary: platform_grasp
    applies_to: [plane]
    params: {edge_width: 0.005, edge_certainty: 0.5}
    description: the hand can be put flat on the surface (palm and fingers inside), or at an edge with the fingers wrapped over it
  g_prismatic:
    elementary: prismatic_grasp
    applies_to: [cylinder]
    params: {radius_width: 0.002, align_sigma: 1.2, end_width: 0.005, mount_cone: 1.0472, cone_width: 0.1396,
             approach_depth: 0.08, reach_map: reach_armar3_right.npz}   # approach_depth: solid assumed behind a
                                                                         # seen surface, m; reach_map: README;
                                                                         # align_sigma: rad, from executed grasps
                                                                         # (docs/validation.md, visual_fit)
    description: a power grasp around a bar of graspable radius, hand across the bar, with room for the palm, a free approach, the palm facing the surface a handle is mounted on, and an arm that reaches it (ARMAR-III's right arm, capability map)
  g_spherical:
    elementary: spherical_grasp
    applies_to: [sphere]
    params: {radius_width: 0.002}
    description: a power grasp around a knob of graspable radius
  support:
    rule: g_platform AND horizontal AND immobile
    description: can carry the robot's weight through this contact (a foot or hand on it), Eq. 10/12
  lean:
    rule: g_platform AND vertical AND immobile
    description: can be leaned against with a hand for balance
  hold:
    rule: g_prismatic AND immobile
    description: a fixed bar to hold on to for balance
  push:
    rule: g_platform AND movable
    description: can be pushed away with the flat hand
  pull:
    rule: g_prismatic AND movable
    description: can be pulled towards the robot by a grasped handle (drawers, doors)
  lift:
    rule: (g_prismatic OR g_platform) AND movable AND NOT large
    description: small and movable, can be lifted with one hand
  turn:
    rule: g_spherical AND movable
    description: a knob that can be turned
  bi_g_platform:
    bimanual: true
    rule: both(g_platform) AND span
    description: both hands flat on the same surface, shoulder-width apart
  bi_g_prismatic:
    bimanual: true
    rule: both(g_prismatic) AND span
    description: both hands around the same bar
  bi_push:
    bimanual: true
    rule: both(push) AND span
    description: pushing a movable object with both hands
  bi_pull:
    bimanual: true
    rule: both(pull) AND span
    description: pulling with both hands on one bar
  bi_lift:
    bimanual: true
    rule: both(g_platform OR g_prismatic) AND movable AND span
    description: lifting a movable object with both hands (large objects included)
