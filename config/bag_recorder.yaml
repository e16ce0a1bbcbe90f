# Parameters of the bag_recorder node (ros2 run affordance_ros bag_recorder --ros-args --params-file config/bag_recorder.yaml).
# Descriptions: `ros2 run affordance_ros bag_recorder --help` and docs/bags.md. Defaults match the code (a test checks).
bag_recorder:
  ros__parameters:
    output: ''                                # bag directory to create (must not exist); empty = rosbag2_YYYY_MM_DD-HH_MM_SS here
    topics: ['']                              # topics to record; [''] = every topic discovered in the graph
    exclude: ['/rosout', '/parameter_events'] # topics never recorded (exact names)
    discovery_period: 0.5                     # seconds between graph checks for new topics / publishers
    queue_depth: 100                          # subscription queue depth (keep last)
    compression: zstd                         # MCAP chunk compression: zstd or none
    duration: 0.0                             # stop after this many seconds (wall time); 0 = until Ctrl-C
    max_messages: 0                           # stop after this many messages in total; 0 = no limit
    progress_period: 0.0                      # seconds between 'recorded N messages' log lines while the count grows; 0 = none
