# Parameters of the validation_executor node (ros2 run affordance_ros validation_executor --ros-args --params-file config/validation_executor.yaml).
# Descriptions: `ros2 run affordance_ros validation_executor --help`. Defaults match the code (a test checks).
validation_executor:
  ros__parameters:
    affordance: g_prismatic                   # affordance to validate: g_prismatic (ARMAR-III grasp), pull (grasp and pull back: pull and g_prismatic evidence) or support (ARMAR-4 foot press)
    robot: armar3                             # robot model used for planning (armar3 | armar4); must match the driver
    mode: autonomous                          # autonomous (run experiments one after the other) or on_request (~/trigger)
    max_uncertainty: 0.3                      # a primitive is validated once the max uncertainty on it is below this
    max_attempts: 3                           # experiments per primitive at most
    candidates: plausible                     # argmax of Eq. 13 over all poses of a primitive, or over its plausible ones (v >= 0.5; see validation/strategy.py)
    max_experiments: 0                        # stop after this many experiments (0 = no limit)
    request_snap: 0.02                        # a pilot request within this distance of a grid pose validates that pose; farther away, the requested pose itself (its outcome spreads to the grid), metres
    eta: 0.8                                  # certainty of an experiment's outcome
    sigma_pos: 0.03                           # positional spread of an outcome, metres (about one grid step: a grasp that holds says little about a pose 10 cm along the bar, where the bar may end)
    sigma_rot: 0.1                            # rotational spread of an outcome, radians (below the grid's 22.5 deg: a hand rolled by one orientation step no longer lies across the bar)
    eta_unreachable: 0.8                      # certainty of 'no placement reaches this pose' (disbelief for this robot)
    sigma_pos_unreachable: 0.01               # positional spread of an unreachable pose, metres (the planner decides each pose: keep it local)
    sigma_rot_unreachable: 0.1                # rotational spread of an unreachable pose, radians
    reach_check: true                         # g_prismatic: before an experiment on a primitive, plan every candidate pose on it not planned yet and publish the ones the robot cannot reach as disbelief (one observation)
    reach_check_max: 64                       # candidate poses planned per primitive at most (highest C_a first); all of them unreachable: no experiments there
    reach_check_budget: 0.25                  # wall seconds of planning per tick during a reach check (the node stays responsive)
    min_closure: 0.1                          # hand closure (0 open, 1 closed) below which the fingers are jammed, not around a bar: no grasp ('blocked')
    arm: right                                # arm (and its hand) for grasps
    leg: left                                 # leg (and its sole) for support presses
    press_depth: 0.05                         # how far past the seen surface the foot is pushed, metres
    heading: 0.0                              # yaw the legged robot faces while pressing, radians
    stance_clearance: 0.02                    # the standing foot's outline keeps this far from every perceived surface above the floor (it stands on the floor, never on the pressed surface), metres
    edge_margin: -0.04                        # the pressing foot's outline stays this far inside the pressed surface's polygon (negative: the heel hangs over the near edge by that much; a loose board tips there), metres
    min_load: 20.0                            # a sole above the surface with the pressing leg's largest joint effort below this never touched it: no outcome ('no_contact'), N m
    pull_distance: 0.15                       # how far a pull draws the grasped handle straight back, metres
    pull_duration: 3.0                        # seconds the pull takes
    pull_min_travel: 0.05                     # the front (camera) or the holding hand came this far: moved (pull a+); less: pull a-, metres
    base_tolerance: [0.01, 0.03]              # base goal reached within (metres, radians)
    joint_tolerance: 0.03                     # a trajectory counts as done within this of its end, radians
    motion_slack: 8.0                         # a motion whose joints are not at its end this long after its duration (plus 0.3 s) aborts the experiment, simulated s
    stall_time: 1.0                           # a motion whose joints stopped (none moved 0.002 rad) this long, short of its end, past its duration, is blocked: the experiment aborts at once, simulated s (0 = off)
    base_timeout: 30.0                        # abort the experiment when the base is not at its goal this long after it was sent, simulated s
    cloud_timeout: 10.0                       # abort a press when no camera cloud newer than the moment asked arrives this long, simulated s (the camera_rate of the driver must be above 1 / this)
    sensor_timeout: 5.0                       # abort the experiment when /joint_states is silent this long (wall s)
    belief_timeout: 20.0                      # wall seconds to wait for the fused belief after an observation
    reset_jump: 0.1                           # a base displacement this much larger than max_base_speed allows between two /base_pose stamps = a driver reset, m
    abort_backoff: 20.0                       # after an aborted experiment its primitive rests this long (wall s, doubling with each further abort there) while others are tried; then its aborted poses are tried last
    max_base_speed: 1.0                       # the fastest the base can move, m/s (for reset detection)
    tick_rate: 20.0                           # state-machine updates per second (wall)
    status_period: 1.0                        # seconds between status messages
    autostart: true                           # configure and activate at start; false: wait for lifecycle transitions (run_graph, launch)
