# How geometric primitives travel as visualization_msgs/msg/MarkerArray (topic /primitives).
#
# affordance_ros/ros_msgs/primitives.py READS this file: marker namespaces, marker types, colours
# and which Marker field holds which primitive parameter all come from here, so changing the
# layout means editing this file (the code has no copy of it).
#
# Exactness. Every parameter of core/primitives.py (Plane, Cylinder, Sphere) is recoverable bit for
# bit from the message:
#   * Marker.id is int32: primitive ids must be in [0, 2**31 - 1].
#   * pose.position, scale and points are float64 (geometry_msgs Point / Vector3): copies are exact.
#   * a factor that is a power of two (2.0: radius -> diameter) multiplies and divides exactly.
#   * Marker.text holds a JSON object whose floats are written with Python's repr (the shortest
#     string that parses back to the same float64) and whose integers are exact: used for values
#     that no native field carries exactly (a unit vector cannot be recovered exactly from a
#     quaternion).
#   * colours are float32 and pose.orientation of a cylinder is computed from its axis: display only,
#     never read back.
# Derived plane properties (centroid, area, extent) are not stored: they are recomputed from the
# exact polygon and normal by the same code, so they are exact too.

format: affordance_ros/primitives
version: 1
message: visualization_msgs/msg/MarkerArray

# Every MarkerArray starts with this marker, so RViz drops the primitives of the previous message.
# Decoders skip it (and any marker whose action is DELETE or DELETEALL).
clear_marker:
  ns: ""
  id: 0
  action: DELETEALL

# Marker.text of every primitive marker: a JSON object (keys below), floats in repr form.
text_encoding: json

# Every marker copies the header (frame_id and stamp) of the point cloud the primitives came from.
# lifetime 0 (forever, until the next DELETEALL), frame_locked false.

kinds:
  plane:
    ns: planes
    marker_type: TRIANGLE_LIST       # RViz draws the polygon as triangles
    color: [0.20, 0.55, 1.00, 0.55]  # display only
    # Display-only settings written on encode and checked on decode.
    pose: identity                   # points are in the header frame as they are
    scale: [1.0, 1.0, 1.0]           # RViz scales TRIANGLE_LIST points by scale: must be 1
    fields:
      id:       {field: id}
      polygon:  {field: points, encoding: triangle_fan}   # (v0 v1 v2) (v0 v2 v3) ... (v0 v[M-2] v[M-1]); needs M >= 3
      normal:   {field: text, key: normal}                # [nx, ny, nz], points to the free side
      offset:   {field: text, key: offset}                # normal . x + offset = 0 on the plane
      inliers:  {field: text, key: inliers}
      residual: {field: text, key: residual}
  cylinder:
    ns: cylinders
    marker_type: CYLINDER
    color: [1.00, 0.55, 0.10, 0.85]
    pose: axis_to_z                  # orientation turns the marker's z axis onto the cylinder axis (display only)
    fields:
      id:       {field: id}
      center:   {field: pose.position}                     # on the axis, midway between the caps
      radius:   {field: scale.x, factor: 2.0, also: [scale.y]}   # RViz wants diameters in x and y
      height:   {field: scale.z}
      axis:     {field: text, key: axis}                   # [ax, ay, az], unit
      inliers:  {field: text, key: inliers}
      residual: {field: text, key: residual}
  sphere:
    ns: spheres
    marker_type: SPHERE
    color: [0.30, 0.85, 0.30, 0.85]
    pose: identity_orientation       # orientation is the identity; position is the centre
    fields:
      id:       {field: id}
      center:   {field: pose.position}
      radius:   {field: scale.x, factor: 2.0, also: [scale.y, scale.z]}   # diameter in x, y and z
      inliers:  {field: text, key: inliers}
      residual: {field: text, key: residual}
