# Synthetic evaluation of Sec. VI-A (Fig. 9): `ros2 run affordance_ros synthetic_evaluation`
# (or `python -m affordance_ros.synthetic.evaluation`). Command-line flags override these.
# The defaults are the paper's protocol: 400 ground truths, sigma_pos = 0.6,
# sigma_rot = pi/8, eta = 0.6.
n_truths: 400
n_observations: 100
sigma_pos: 0.6                 # domain units (the position domain is [-10, 10]^2)
sigma_rot: 0.39269908169872414 # radians (pi / 8)
eta: 0.6
seed: 0
grid_size: 100                 # evaluation grid: grid_size x grid_size points per domain
min_halfspaces: 1              # each ground truth intersects this many ...
max_halfspaces: 4              # ... to this many random half-planes
min_positive_fraction: 0.05    # ground truths covering less (or more than 1 - this) are redrawn
position_extent: 10.0          # positions in [-extent, extent]^2
orientation_extent: 1.5707963267948966  # roll and pitch in [-extent, extent]^2 (pi / 2)
kernel_cutoff: 0.0             # 0 = exact, unbounded kernel; > 0 = bounded support (see README)
report_at: [1, 2, 5, 10, 25, 50, 100]
output_dir: results/synthetic
