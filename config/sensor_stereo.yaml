# Sensor model of an active stereo camera (Intel RealSense D435-class, 848 x 480 depth), for the primitive_extractor:
#   --params-file config/primitive_extractor.yaml --params-file config/sensor_stereo.yaml
# Stereo depth error grows with r^2: RMS = r^2 x subpixel / (focal length in px x baseline), the formula of Intel's
# D400-series data sheet. With its figures for the D435 (baseline 50 mm, 87 deg horizontal field of view at 848 px:
# focal ~447 px, subpixel RMS 0.08): 0.08 / (447 x 0.05) = 3.6e-3 /m. Depth comes in 1 mm units (negligible
# quantization). Not measured here: no stereo cloud ships with the repository (the four in test/data/real are all
# Kinect v1-class: their depth steps are 2.9e-3 r^2).
primitive_extractor:
  ros__parameters:
    sensor_noise_base: 0.0
    sensor_noise_quadratic: 0.0036
    sensor_quantization_quadratic: 0.0
