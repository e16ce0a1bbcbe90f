"""
Belief grids as visualization_msgs/MarkerArray for RViz, coloured by Fig. 6.

One POINTS marker per affordance (namespace = affordance name, id 0). A
position carries K orientations; the marker shows, per position, the
orientation with the highest decision value v, coloured by the HSL
projection (hue from v, lightness from uncertainty). At most ``max_points``
positions per affordance (evenly subsampled). No rclpy import.
"""

from __future__ import annotations

import numpy as np

from ..core.belief import BeliefGrid, best_per_position
from ..core.color import belief_colors


def belief_marker(
    name: str,
    grid: BeliefGrid,
    *,
    frame_id: str = "world",
    stamp=None,
    max_points: int = 20000,
    scale: float = 0.02,
):
    """One POINTS marker (namespace ``name``) of a unimanual belief grid."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker

    m = Marker()
    m.header.frame_id = frame_id
    if stamp is not None:
        m.header.stamp = stamp
    m.ns = name
    m.id = 0
    m.type = Marker.POINTS
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = float(scale)
    pos, rows = best_per_position(grid)
    if len(rows) > max_points:
        keep = np.linspace(0, len(rows) - 1, max_points).astype(np.intp)
        pos, rows = pos[keep], rows[keep]
    rgb = belief_colors(grid.masses)[rows] if len(rows) else np.zeros((0, 3))
    m.points = [Point(x=x, y=y, z=z) for x, y, z in pos.tolist()]
    m.colors = [ColorRGBA(r=r, g=g, b=b, a=1.0) for r, g, b in rgb.tolist()]
    return m
