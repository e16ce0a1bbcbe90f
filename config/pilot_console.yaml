# Parameters of the pilot console (ros2 run affordance_ros pilot_console --ros-args --params-file config/pilot_console.yaml).
# Descriptions: `ros2 run affordance_ros pilot_console --help`. Defaults match the code (a test checks).
pilot_console:
  ros__parameters:
    host: 127.0.0.1                 # interface to listen on; any non-loopback address requires a token
    port: 8765                      # port of the console (WebSocket and the page); 0 = any free port
    token: ''                       # token clients must present (?token=...); never logged. Needed off loopback
    token_file: ''                  # file holding the token (wins over token)
    affordances: ['']               # affordances to serve; [''] = every affordance of the hierarchy
    hierarchy_file: ''              # affordance hierarchy YAML; empty = the package's config/affordances.yaml
    camera_topic: camera/points    # the camera cloud to show; empty = none
    camera_max_points: 200000       # camera points sent per cloud at most (evenly subsampled)
    camera_period: 0.5              # seconds between camera clouds sent at least (a 30 Hz camera must not starve the pilot's commands)
    executor: validation_executor  # the executor whose trigger / pause / stop services the pilot calls
    sigma_pos: 0.05                 # spread of a pilot's statement on a pose, metres (unless the message says)
    sigma_rot: 0.785                # rotational spread of a pilot's statement, radians
    max_message_bytes: 65536        # client messages larger than this are rejected
    static_dir: ''                  # directory of the pilot page on the same port; empty = the package's web/dist (scripts/setup_env.sh builds it), none = no page
    summary_period: 1.0             # seconds between /pilot/summary messages
