# Sensor model of a Kinect v1-class structured-light camera (PrimeSense: Kinect v1, Xtion Pro, Carmine),
# for the primitive_extractor: ros2 run affordance_ros primitive_extractor --ros-args
#   --params-file config/primitive_extractor.yaml --params-file config/sensor_kinect_v1.yaml
# sigma(r) = sqrt((base + quadratic r^2)^2 + (quantization r^2)^2 / 12), r = range in metres (perception/sensor.py).
# Evidence (docs/perception.md, "Sensor models"; measured by python -m affordance_ros.perception.sensor_evidence):
# * quantization 2.89e-3 /m: the depth step between neighbouring distinct depth values of the four shipped
#   clouds (test/data/real), 2.80-2.95e-3 x r^2 from 1 to 9 m; equal to 1 / (8 f b) for disparity in 1/8 pixel,
#   f ~ 580 px and baseline b ~ 7.5 cm (the PrimeSense design figures);
# * noise 0.7 mm + 0.7e-3 r^2: the robust spread of flat patches around their plane beyond what quantization
#   explains, 0.9-1.2 mm at 0.6-0.9 m (carpet, table) and about 20 mm at 5.3 m (office back wall).
primitive_extractor:
  ros__parameters:
    sensor_noise_base: 0.0007
    sensor_noise_quadratic: 0.0007
    sensor_quantization_quadratic: 0.00289
    # The coarse grid of the plane stage at the sensor's scale: a Kinect v1's pixels are 1.7 mm apart per metre
    # of range and its depth error is 4-28 mm at 2-5 m, so 5 cm voxels lose nothing a 2.5 cm grid sees on the
    # shipped clouds (the section-2 facts of test_perception_real.py hold with both) and cost a third as much
    # (office1: 16,800 coarse voxels instead of 48,600).
    plane_voxel_size: 0.05
    plane_normal_radius: 0.08
    plane_component_cell: 0.06
    plane_split_cell: 0.075
    # At this sensor's resolution the clusters beyond the 20 largest are clutter (on the four shipped clouds the
    # primitives are the same with 20 and with the default 60; office1's object stage ~165 -> ~130 ms).
    cluster_max_count: 20
