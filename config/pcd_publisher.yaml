# Parameters of pcd_publisher (plays .pcd files as a camera: /camera/points + /camera/pose).
# Defaults equal to the code's declarations (test_node_configs.py keeps the two equal).
pcd_publisher:
  ros__parameters:
    path: ""                               # a .pcd file or a folder of .pcd files (name order)
    frame_id: camera_optical               # frame of the clouds: the camera's optical frame (z forward, x right, y down)
    world_frame: world                     # frame of /camera/pose
    camera_position: [0.0, 0.0, 0.0]       # camera position in world_frame (m)
    camera_orientation: [0.0, 0.0, 0.0, 1.0]   # quaternion x y z w: optical frame -> world
    rate: 1.0                              # clouds per second
    loop: false                            # start again after the last file
    publish_pose: true                     # publish /camera/pose with every cloud (same stamp)
    wait_for_subscriber: true              # the first cloud waits for a /camera/points subscriber
