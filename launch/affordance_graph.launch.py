"""
ROS 2 launch file of the affordance_ros graph, for users with a full ROS 2 installation.

    ros2 launch affordance_ros affordance_graph.launch.py graph:=graph_kitchen.yaml
    [namespace:=robot1]
    ros2 launch affordance_ros affordance_graph.launch.py host:=robot   # only the nodes placed on
    this machine

It starts the nodes listed in config/<graph> (the same file the graph runner
reads), each its own process, with the graph runner's own rules
(:func:`affordance_ros.graph.cli.graph_nodes`): the lifecycle-managed nodes start
unconfigured and a lifecycle_manager node brings them up in order. When any
node exits (the manager exits 1 when a transition fails), the launch shuts
down. launch_ros is not installable where this package is developed; a test
checks that this file parses and names only existing executables and config
files.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from affordance_ros.graph.cli import graph_nodes

PACKAGE = "affordance_ros"


def _nodes(context, *args, **kwargs):
    share = get_package_share_directory(PACKAGE)
    graph = LaunchConfiguration("graph").perform(context)
    path = graph if os.path.isabs(graph) else os.path.join(share, "config", graph)
    namespace = LaunchConfiguration("namespace").perform(context) or None
    host = LaunchConfiguration("host").perform(context)
    return [
        Node(
            package=PACKAGE,
            executable=n.executable,
            name=n.name,
            namespace=n.namespace,
            output="screen",
            parameters=[*n.param_files, n.params],
            remappings=list(n.remaps.items()),
            on_exit=[Shutdown(reason=f"{n.name} exited")],
        )
        for n in graph_nodes(path, namespace, host)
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
