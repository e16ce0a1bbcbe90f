"""The Fig. 6 HSL mapping and PNG rendering of 2D slices."""

import numpy as np
import pytest

from affordance_ros.core.belief import Masses
from affordance_ros.core.color import belief_colors, hsl_to_rgb
from affordance_ros.core.render import render_slices


@pytest.mark.parametrize(
    "h,s,lightness,rgb",
    [
        (0, 1, 0.5, (1, 0, 0)),
        (120, 1, 0.5, (0, 1, 0)),
        (60, 1, 0.5, (1, 1, 0)),
        (240, 1, 0.5, (0, 0, 1)),
        (300, 1, 0.5, (1, 0, 1)),
        (180, 1, 0.5, (0, 1, 1)),
        (77, 0.3, 1.0, (1, 1, 1)),
        (200, 0.8, 0.0, (0, 0, 0)),
        (360, 1, 0.25, (0.5, 0, 0)),
        (0, 0, 0.4, (0.4, 0.4, 0.4)),
    ],
)
def test_hsl_to_rgb_known_values(h, s, lightness, rgb):
    np.testing.assert_allclose(hsl_to_rgb(h, s, lightness), rgb, atol=1e-12)


def test_belief_colors_follow_fig6():
    m = Masses(
        np.array([1.0, 0.0, 0.0, 0.5]),
        np.array([0.0, 1.0, 0.0, 0.0]),
        np.array([0.0, 0.0, 1.0, 0.5]),
    )
    c = belief_colors(m)
    np.testing.assert_allclose(c[0], [0, 0.5, 0], atol=1e-12)  # certain a+: dark green
    np.testing.assert_allclose(c[1], [0.5, 0, 0], atol=1e-12)  # certain a-: dark red
    np.testing.assert_allclose(c[2], [1, 1, 0.8], atol=1e-12)  # vacuous: light yellow
    assert c[3][1] > c[3][0] > c[3][2]  # leaning a+: yellow-green, mid lightness
    lightness = (c.max(axis=1) + c.min(axis=1)) / 2
    assert lightness[2] > lightness[3] > lightness[0]


def test_render_slices_writes_a_png_with_the_right_colours(tmp_path):
    import matplotlib.image as mpimg

    n = 40
    green = Masses(np.ones((n, n)), np.zeros((n, n)), np.zeros((n, n)))
    red = Masses(np.zeros((n, n)), np.ones((n, n)), np.zeros((n, n)))
    path = render_slices(
        tmp_path / "out" / "slices.png",
        [
            {"masses": green, "extent": (-10, 10, -10, 10), "title": "green"},
            {
                "masses": red,
                "extent": (-10, 10, -10, 10),
                "observations": (np.array([[0.0, 0.0]]), np.array([False])),
            },
        ],
    )
    img = mpimg.imread(path)
    assert img.shape[0] > 100 and img.shape[1] > 2 * img.shape[0] * 0.8
    h, w = img.shape[:2]
    left = img[h // 2, int(w * 0.25), :3]
    right = img[int(h * 0.3), int(w * 0.8), :3]
    assert left[1] > 0.4 and left[0] < 0.1  # dark green panel
    assert right[0] > 0.4 and right[1] < 0.1  # dark red panel
