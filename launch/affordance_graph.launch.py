"""
ROS 2 launch file of the affordance_ros graph, for users with a full ROS 2 installation.

    ros2 launch affordance_ros affordance_graph.launch.py graph:=graph_kitchen.yaml
    [namespace:=robot1]
    ros2 launch affordance_ros affordance_graph.launch.py host:=robot   # only the nodes placed on
    this machine

It starts the nodes listed in config/<graph> (the same file the graph runner
reads), each its own process. launch_ros is not installable where this
package is developed; a test checks that this file parses and names only
existing executables and config files.
"""

import os

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "affordance_ros"


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory(PACKAGE)
    graph = LaunchConfiguration("graph").perform(context)
    path = graph if os.path.isabs(graph) else os.path.join(share, "config", graph)
    with open(path) as fh:
        spec = yaml.safe_load(fh)
    namespace = LaunchConfiguration("namespace").perform(context) or spec.get("namespace") or ""
    host = LaunchConfiguration("host").perform(context)
    return [
        Node(
            package=PACKAGE,
            executable=n["executable"],
            name=n["name"],
            namespace=namespace,
            output="screen",
            parameters=[n.get("parameters") or {}],
        )
        for n in spec["nodes"]
        if not host or n.get("host", "") == host
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument(
            "graph",
            default_value="graph_kitchen.yaml",
            description="graph file in the package's config/ (or an absolute path)",
        ),
        DeclareLaunchArgument(
            "namespace",
            default_value="",
            description="namespace of every node (the topic names are relative)",
        ),
        DeclareLaunchArgument(
            "host",
            default_value="",
            description="start only the nodes whose 'host' in the graph file is this; empty = all",
        ),
        OpaqueFunction(function=_nodes),
    ])
