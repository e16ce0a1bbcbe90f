# Parameters of the evidence_fusion node (ros2 run affordance_ros evidence_fusion --ros-args --params-file config/evidence_fusion.yaml).
# Descriptions: `ros2 run affordance_ros evidence_fusion --help`. Defaults match the code (a test checks).
evidence_fusion:
  ros__parameters:
    hierarchy_file: ''                        # affordance hierarchy YAML; empty = the package's config/affordances.yaml
    affordances: ['']                         # affordances to fuse (their rule operands are added); [''] = all
    sigma_pos: 0.05                           # default positional spread of a selective observation, metres
    sigma_rot: 0.39269908169872414            # default rotational spread of a selective observation, radians
    kernel_cutoff: 1.0e-09                    # kernel values below this are treated as zero (bounded support; 0 = exact)
    combination_rule: dempster                # dempster (the paper's) or yager (conflict becomes uncertainty)
    kernel: isotropic                         # isotropic (Eq. 8, the paper's; measured better, docs/validation.md) or primitive_frame (spread in the frame of the observation's primitive, onto no other)
    gone_half_life: 300.0                     # s after which evidence on a primitive no longer seen counts half (at its last place); 0 = dropped at once
    reidentify_distance: 0.03                 # m: a primitive still where it was last seen (another id there inherits its evidence)
    reidentify_angle_deg: 10.0                # ... and within this turn of its axis or normal
    anchor_max_shift: 0.5                     # m: a tracked primitive moved at most this far takes its evidence along (a pulled drawer)
    anchor_max_turn_deg: 45.0                 # ... and turned at most this much
    anchor_radius_tolerance: 0.01             # m: a bar or sphere of another radius is not the anchored one
    journal_path: ~/.ros/affordance_ros/evidence_journal.jsonl # append-only journal of accepted observations, replayed on start; empty = no journal
    journal_fsync: true                       # fsync the journal before its records are applied (crash-safe)
    map_id: ''                                # the map (scene) the evidence belongs to: records carry it, only its records are replayed; '' = the unnamed map
    frame_id: world                           # frame of published grids and markers
    max_points: 5000000                       # belief grids with more poses are rejected
    marker_max_points: 20000                  # points per affordance in /affordances/markers (subsampled)
    marker_scale: 0.02                        # marker point size, metres
    status_period: 1.0                        # seconds between /affordances/status messages
    marker_period: 1.0                        # at most one /affordances/markers update per this many seconds
    batch_period: 0.01                        # seconds between fusing the observations received meanwhile (one batch, one publish)
    autostart: true                           # configure and activate at start; false: wait for lifecycle transitions (run_graph, launch)
