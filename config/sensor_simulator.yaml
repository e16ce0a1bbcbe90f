# Sensor model of the simulator's camera (sim/camera.py: PyBullet TinyRenderer depth, float depth buffer, no noise),
# the default of config/primitive_extractor.yaml: every distance threshold stays at its configured minimum.
# Measured: the simulator's labelled points lie within 1 mm of their URDF surfaces (docs/perception.md, accuracy).
primitive_extractor:
  ros__parameters:
    sensor_noise_base: 0.0
    sensor_noise_quadratic: 0.0
    sensor_quantization_quadratic: 0.0
