"""
Conversions between the package's plain data and ROS 2 messages.

Every module here works on message objects only (no rclpy node, no DDS), so it
can be unit-tested without starting ROS. Message classes are imported lazily
where they are built, so parsing code also accepts duck-typed message objects.
"""
