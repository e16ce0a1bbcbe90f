"""
Depth-sensor model: the expected depth error of a point as a function of its range.

Structured-light (Kinect v1-class) and stereo cameras measure disparity, and
depth is inversely proportional to it: a fixed disparity error or disparity
step becomes a depth error that grows with the square of the range r,

    noise      sigma_n(r) = sensor_noise_base + sensor_noise_quadratic * r^2
    step       q(r)       = sensor_quantization_quadratic * r^2
    expected   sigma(r)   = sqrt(sigma_n(r)^2 + q(r)^2 / 12)

(the quantization error is uniform over one step: standard deviation
q / sqrt(12)). The extractor's distance thresholds are a number of sigmas of
this, never below their configured minimum in metres, so that a far wall
whose depths come in 7 cm slabs (Kinect v1 at 5 m) is one plane and not five.
The range is measured from the sensor origin (frame-independent; it is at
least the depth along the optical axis). Parameters per sensor kind and the
evidence for them: docs/perception.md, config/sensor_*.yaml.
"""

from __future__ import annotations

import numpy as np

__all__ = ["depth_sigma"]


def depth_sigma(params, ranges) -> np.ndarray:
    """Return the expected depth error (m) at ``ranges`` (m) for the sensor model of ``params``."""
    r2 = np.square(np.asarray(ranges, dtype=np.float64))
    noise = params.sensor_noise_base + params.sensor_noise_quadratic * r2
    step = params.sensor_quantization_quadratic * r2
    return np.sqrt(noise * noise + step * step / 12.0)
