# Parameters of the primitive_extractor (affordance_ros.perception). Every threshold of the
# pipeline lives here; this file is the only source of the defaults (the code has none).
# Lengths in metres, angles in degrees. See docs/perception.md for the pipeline.
primitive_extractor:
  ros__parameters:
    # ---- input ------------------------------------------------------------------------------
    max_points: 2000000              # clouds with more points are rejected (a 640x480 cloud has 307200)
    min_range: 0.1                   # points nearer the sensor origin are dropped
    max_range: 8.0                   # points farther from the sensor origin are dropped (also bounds the voxel grid)
    sensor_origin: [0.0, 0.0, 0.0]   # sensor position in the cloud's frame; plane normals point towards it
    random_seed: 0                   # RANSAC seed: the same cloud always gives the same primitives
    reuse_identical: true            # a bit-identical repeat of the previous cloud (and pose) reuses its primitives
    max_frames: 0                    # node: clouds processed before further ones are ignored (0 = all; 1 = perceive once)
    world_frame: world               # node: clouds in another frame are camera-frame clouds, moved into this frame
    camera_pose_source: topic        # node: their camera pose: topic (/camera/pose) or parameter (the two below)
    camera_position: [0.0, 0.0, 0.0]           # node: static camera position in world_frame
    camera_orientation: [0.0, 0.0, 0.0, 1.0]   # node: static camera orientation, quaternion x y z w (optical -> world)
    pose_wait: 2.0                   # node: wall seconds a cloud waits for the /camera/pose of its stamp
    start_time: 0.0                  # node: clouds stamped before this (seconds) are ignored (0 = none)

    # ---- sensor model: expected depth error sigma(r) = sqrt((base + quadratic r^2)^2 + (quantization r^2)^2 / 12)
    # at range r (perception/sensor.py). Presets with their evidence: config/sensor_*.yaml, docs/perception.md.
    # Default: Kinect v1-class structured light (the four shipped real clouds; the simulator's noise-free
    # clouds are at most 2.5 m away, where every threshold below stays at its minimum or near it).
    sensor_noise_base: 0.0
    sensor_noise_quadratic: 0.0
    sensor_quantization_quadratic: 0.0

    # ---- plane stage: coarse voxel grid, Open3D normals and sequential plane RANSAC -----------
    plane_voxel_size: 0.025          # voxel edge of the coarse grid
    plane_max_coarse_points: 50000   # more coarse points (clutter, noise) are randomly thinned to this (time bound)
    plane_normal_radius: 0.04        # Open3D normal estimation (hybrid search) radius ...
    plane_normal_max_nn: 9           # ... and neighbour limit
    plane_normal_steps: 2.0          # where depth steps q(r) are coarse, normals span >= 2 steps (on cells of ...
    plane_normal_max_scale: 0.2      # ... at most 0.2 m; only with sensor_quantization_quadratic > 0)
    plane_distance_threshold: 0.012  # RANSAC inlier distance (coarse points), at least; or plane_noise_sigmas x sigma(r)
    plane_normal_threshold_deg: 15.0 # inlier normals within this angle of the plane normal
    plane_ransac_n: 3                # points per RANSAC hypothesis
    plane_ransac_iterations: 200     # RANSAC hypotheses per plane (scored all at once)
    plane_ransac_sample: 1000        # RANSAC runs on at most this many random coarse points per plane
    plane_min_inliers: 30            # coarse points per accepted plane component
    plane_component_cell: 0.04       # grid cell splitting a RANSAC plane into connected components
    plane_component_steps: 1.5       # ... at least 1.5 depth steps q(r) at the plane's far end (90th percentile range)
    plane_point_threshold: 0.012     # full-resolution point-to-plane distance for plane membership: at least ...
    plane_point_threshold_max: 0.035 # ... and at most this; in between plane_noise_sigmas x the plane's measured noise
    plane_noise_sigmas: 3.0
    plane_noise_stride: 8            # every 8th point measures the noise (robust: 1.4826 x median |distance|)
    plane_min_voxel_members: 3       # members fewer than 3 in their voxel are strays: not used for hull / curvature
    plane_grow_cells: 2              # a plane claims points up to 2 coarse cells beyond its RANSAC inliers
    plane_fit_stride: 3              # least-squares refit from every 3rd member point (plenty on big planes)
    plane_max_curvature: 3.0         # 1/m: planes whose members bend more (radius < 33 cm) ...
    plane_max_sag: 0.005             # ... by more than 5 mm across the patch are rejected (curved surfaces)
    plane_curvature_sample: 600      # members per plane used for that quadratic fit
    plane_min_area: 0.015            # m^2, convex-hull area of an accepted plane
    plane_min_width: 0.04            # short side of the minimum-area bounding rectangle
    plane_min_fill: 0.9              # planes filling < 90% of their convex hull are cut into parts that do (0 = never)
    plane_split_cell: 0.04           # grid cell of that fill test and of the straight cuts (>= 1.5 x plane_voxel_size)
    plane_split_max_depth: 4         # at most 4 cuts in a row (<= 16 parts per plane)
    plane_max_planes: 40             # stop after this many planes
    plane_max_failures: 6            # stop after this many consecutive rejected RANSAC planes

    # ---- object stage: fine voxel grid on the points no plane explains ------------------------
    object_voxel_size: 0.005         # voxel edge of the fine grid
    object_normal_radius: 0.02       # Open3D normal estimation radius ...
    object_normal_max_nn: 12         # ... and neighbour limit
    object_max_points: 60000         # more fine points are randomly thinned to this before clustering (time bound)
    cluster_voxel_size: 0.01         # DBSCAN on a 1 cm grid of the fine points (fine voxels inherit the labels)
    cluster_eps: 0.015               # DBSCAN neighbourhood radius (Open3D)
    cluster_min_points: 4            # DBSCAN core-point neighbourhood size (on the 1 cm grid)
    cluster_min_size: 30             # clusters with fewer fine points are not fitted
    cluster_max_size: 20000          # clusters with more fine points are not fitted
    cluster_max_count: 60            # at most 60 clusters are fitted, the largest first (bounds the time)
    max_primitives_per_cluster: 2    # sequential fits per cluster (inliers removed after each)
    fit_score_points: 200            # RANSAC hypotheses are scored on at most this many points
    fit_min_pair_angle_deg: 8.0      # cylinder samples need normals at least this far apart
    fit_refine_iterations: 6         # Gauss-Newton iterations of the least-squares refinement
    fit_candidates: 3                # the 3 best cylinder hypotheses are refined in turn until one is accepted
    fit_min_score: 0.15              # hypotheses explaining < 15% of the scored points are not refined (quick exit)
    fit_refine_rounds: 1             # inlier re-selection + least-squares rounds on the fine points
    fit_min_inlier_ratio: 0.35       # the first model must have 35% of the cluster on its surface (distance only)
    fit_noise_sigmas: 1.5            # cylinder / sphere distance thresholds: 1.5 sigma of the depth noise the
    fit_distance_threshold_max: 0.008 # planes measured at the cluster's range (sigma = s r^2), at most 8 mm
    fit_convex_only: true            # only convex cylinders / spheres (rejects concave corners between planes)
    fit_removal_factor: 2.0          # after a fit, cluster points within 2 x its distance threshold are removed

    cylinder_enabled: true
    cylinder_distance_threshold: 0.004   # |distance to axis - radius|
    cylinder_normal_threshold_deg: 35.0  # point normal vs radial direction
    cylinder_ransac_iterations: 100
    cylinder_min_inliers: 30
    cylinder_radius_min: 0.005
    cylinder_radius_max: 0.2
    cylinder_min_height: 0.03
    cylinder_max_gap: 0.01               # height = longest run of inliers along the axis without a 1 cm gap
    cylinder_min_arc_deg: 60.0           # inliers must cover at least this arc of the circumference
    cylinder_min_silhouette: 0.85        # (5th-95th percentile width of the inliers across the axis, seen from the sensor, ...
    cylinder_min_radius_sigmas: 2.5      # radius >= 2.5 sigma(r) of the sensor model (a curvature the sensor resolves)
    cylinder_silhouette_spacing: 1.0     # ... plus this many sample spacings: median nearest-neighbour distance) over the diameter (bars: 0.9-1.1)

    sphere_enabled: true
    sphere_distance_threshold: 0.004     # |distance to centre - radius|
    sphere_normal_threshold_deg: 35.0
    sphere_ransac_iterations: 100
    sphere_min_inliers: 30
    sphere_radius_min: 0.02
    sphere_radius_max: 0.3
    sphere_min_cone_deg: 30.0            # inlier normals must spread at least this much
    sphere_min_isotropy: 0.3             # inlier directions spread in 2-D (a cylinder band spreads in 1-D only)
    sphere_min_radius_sigmas: 2.5        # radius >= 2.5 sigma(r) of the sensor model
    sphere_skip_ratio: 0.6               # no sphere is tried when a cylinder explains 60% of the cluster
    sphere_stub_ratio: 0.75              # a sphere is dropped if a cylinder of any height explains 75% of it (a bar stub)
    sphere_preference: 0.9               # sphere wins if its inliers >= 0.9 x the cylinder's

    # ---- tracking: ids stay the same across frames of one scene --------------------------------
    track_position_tolerance: 0.06       # centroid / centre distance for a match
    track_angle_tolerance_deg: 10.0      # normal / axis angle for a match
    track_offset_tolerance: 0.03         # plane offset difference for a match
    track_radius_tolerance: 0.01         # radius difference for a match
    track_max_missed_frames: 5           # a track is kept this many frames without a match
    autostart: true                           # configure and activate at start; false: wait for lifecycle transitions (run_graph, launch)
