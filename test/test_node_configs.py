"""
Every node's parameters.

Declared with descriptions, and config/<node>.yaml matches the defaults.
"""

import importlib
import pkgutil

import pytest

import affordance_ros.nodes as nodes_pkg
from affordance_ros.nodes.common import defaults_file, usage

NODE_MODULES = sorted(
    m.name
    for m in pkgutil.iter_modules(nodes_pkg.__path__)
    if hasattr(importlib.import_module(f"affordance_ros.nodes.{m.name}"), "PARAMS")
)


def test_there_are_nodes():
    assert {"belief_evaluator", "evidence_fusion"} <= set(NODE_MODULES)


@pytest.mark.parametrize("module", NODE_MODULES)
def test_config_file_matches_declared_defaults(module):
    mod = importlib.import_module(f"affordance_ros.nodes.{module}")
    declared = {p.name: p.default for p in mod.PARAMS}
    assert len(declared) == len(mod.PARAMS), "duplicate parameter names"
    assert defaults_file(mod.NODE) == declared
    for p in mod.PARAMS:
        assert p.description, p.name
        if p.range is not None:
            assert p.range[0] <= p.default <= p.range[1], p.name


@pytest.mark.parametrize("module", NODE_MODULES)
def test_help_lists_every_parameter(module, capsys):
    mod = importlib.import_module(f"affordance_ros.nodes.{module}")
    assert mod.main(["prog", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ros2 run affordance_ros")
    for p in mod.PARAMS:
        assert f"  {p.name} (" in out
    assert usage(mod.NODE, mod.DESCRIPTION, mod.PARAMS, mod.TOPICS) in out


def test_nodes_use_the_package_dds_profile_unless_one_is_chosen():
    import xml.etree.ElementTree as ET

    from affordance_ros.nodes.common import use_dds_profile

    env = {}
    path = use_dds_profile(env)
    assert path and env["FASTRTPS_DEFAULT_PROFILES_FILE"] == path
    root = ET.parse(path).getroot()  # well-formed, with the two settings docs/graph.md explains
    text = ET.tostring(root, encoding="unicode")
    assert "segment_size" in text and "heartbeatPeriod" in text
    mine = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/elsewhere.xml"}
    assert (
        use_dds_profile(mine) is None
        and mine["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/elsewhere.xml"
    )
    other = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert use_dds_profile(other) is None and "FASTRTPS_DEFAULT_PROFILES_FILE" not in other
