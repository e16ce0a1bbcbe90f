# Parameters of the bag_player node (ros2 run affordance_ros bag_player --ros-args --params-file config/bag_player.yaml -p bag:=PATH).
# Descriptions: `ros2 run affordance_ros bag_player --help` and docs/bags.md. Defaults match the code (a test checks).
bag_player:
  ros__parameters:
    bag: ''                                   # bag directory to play (required)
    rate: 1.0                                 # playback speed factor (2.0 = twice as fast)
    loop: false                               # replay again from start_offset when the end is reached, until Ctrl-C
    start_offset: 0.0                         # seconds of bag time skipped at the start
    clock_frequency: 0.0                      # publish /clock (rosgraph_msgs/Clock, bag time) at this rate, Hz; 0 = off
    topics: ['']                              # topics of the bag to play; [''] = all
    remap: ['']                               # renames 'FROM:=TO' from bag topic to published topic; [''] = none
    delay: 0.5                                # seconds between creating the publishers and the first message (DDS discovery)
    wait_for_subscribers: 0                   # first wait until every volatile topic has this many subscribers
    wait_timeout: 10.0                        # stop waiting for subscribers after this many seconds and play anyway
    keep_alive: 0.0                           # seconds to stay up after the last message (latched topics stay available); < 0 = until Ctrl-C
    skip_unknown_types: false                 # skip topics whose message type is not installed instead of failing
