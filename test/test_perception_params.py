"""
config/primitive_extractor.yaml is the single source of the extractor's parameters.

That source is complete and valid.
"""

import dataclasses

import pytest
import yaml

from affordance_ros.paths import config_path
from affordance_ros.perception.params import (
    ExtractorParams,
    NODE_KEYS,
    ParameterError,
    load_params,
    param_specs,
    read_param_file,
)


def test_config_defines_every_parameter_once():
    raw = read_param_file(config_path("primitive_extractor.yaml"))
    assert set(raw) == set(ExtractorParams.names()) | set(NODE_KEYS)
    text = config_path("primitive_extractor.yaml").read_text()
    for name in raw:  # a duplicated key would silently win in YAML
        assert text.count(f"\n    {name}:") == 1, name


def test_yaml_types_match_the_declared_types():
    """ROS 2 types parameters from the file: a float parameter written as 3 would be an integer."""
    raw = yaml.safe_load(config_path("primitive_extractor.yaml").read_text())[
        "primitive_extractor"
    ]["ros__parameters"]
    for f in dataclasses.fields(ExtractorParams):
        value = raw[f.name]
        expected = {"int": int, "float": float, "bool": bool, "list": list, "str": str}[f.type]
        assert type(value) is expected, (f.name, value)


def test_load_and_override():
    p = load_params()
    assert p.plane_voxel_size > 0 and p.cylinder_radius_min < 0.01 < 0.02 < p.cylinder_radius_max
    q = load_params(overrides={"plane_voxel_size": 0.03, "sensor_origin": [1, 2, 3]})
    assert q.plane_voxel_size == 0.03 and q.sensor_origin == [1.0, 2.0, 3.0]
    assert p.plane_voxel_size != 0.03  # the original is unchanged (frozen)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"no_such_parameter": 1}, "unknown"),
        ({"plane_voxel_size": -0.01}, "outside"),
        ({"plane_voxel_size": "big"}, "finite number"),
        ({"max_points": 2.5}, "integer"),
        ({"cylinder_enabled": 1}, "boolean"),
        ({"sensor_origin": [0, 0]}, "3 finite"),
        ({"sensor_origin": [0, 0, float("nan")]}, "finite"),
        ({"min_range": 9.0, "max_range": 8.0}, "min_range"),
        ({"cylinder_radius_min": 0.3, "cylinder_radius_max": 0.2}, "cylinder_radius_min"),
        ({"plane_normal_threshold_deg": 120.0}, "outside"),
        ({"plane_voxel_size": float("inf")}, "finite"),
    ],
)
def test_invalid_values_rejected(changes, match):
    with pytest.raises(ParameterError, match=match):
        load_params().replace(**changes)


def test_missing_parameter_rejected(tmp_path):
    raw = read_param_file(config_path("primitive_extractor.yaml"))
    del raw["cluster_eps"]
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({"primitive_extractor": {"ros__parameters": raw}}))
    with pytest.raises(ParameterError, match="missing.*cluster_eps"):
        load_params(path)
    path.write_text(yaml.safe_dump({"other_node": {"ros__parameters": raw}}))
    with pytest.raises(ParameterError, match="ros__parameters"):
        load_params(path)


def test_param_specs_for_the_node():
    specs = param_specs()
    assert [s.name for s in specs] == ExtractorParams.names()
    defaults = load_params().as_dict()
    for s in specs:
        assert s.description and s.default == defaults[s.name]
        if s.range is not None:
            assert s.range[0] <= s.default <= s.range[1], s.name
            assert type(s.range[0]) is type(s.default) or isinstance(s.default, int), s.name


def test_docs_mention_every_parameter():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "perception.md").read_text()
    missing = [n for n in ExtractorParams.names() if f"`{n}`" not in doc]
    assert not missing, f"docs/perception.md does not mention {missing}"


def test_sensor_presets_and_frame_parameters():
    from affordance_ros.perception.params import SENSORS, ParameterError, sensor_preset

    for name in SENSORS:
        preset = sensor_preset(name)
        assert {
            "sensor_noise_base",
            "sensor_noise_quadratic",
            "sensor_quantization_quadratic",
        } <= set(preset)
        assert load_params(sensor=name).sensor_noise_quadratic == preset["sensor_noise_quadratic"]
    assert (
        load_params(sensor="simulator") == load_params()
    )  # the default is the simulator's camera
    with pytest.raises(ParameterError, match="unknown sensor"):
        sensor_preset("lidar")
    with pytest.raises(ParameterError, match="camera_pose_source"):
        load_params(overrides={"camera_pose_source": "tf"})
    with pytest.raises(ParameterError, match="camera_orientation"):
        load_params(overrides={"camera_orientation": [0.0, 0.0, 0.0, 0.0]})
    with pytest.raises(ParameterError, match="must be a string"):
        load_params(overrides={"world_frame": 3})


def test_perception_is_ros_free():
    """
    affordance_ros/perception works on numpy arrays.

    No rclpy, no message packages, no ros_msgs.
    """
    import re
    from pathlib import Path

    pkg = Path(__file__).resolve().parents[1] / "affordance_ros" / "perception"
    pattern = re.compile(
        r"^\s*(from|import)\s+(rclpy|[a-z_]+_msgs\b|\.\.ros_msgs|affordance_ros\.ros_msgs)", re.M
    )
    offenders = [p.name for p in pkg.glob("*.py") if pattern.search(p.read_text())]
    assert not offenders, offenders
