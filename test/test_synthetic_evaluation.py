"""The Sec. VI-A synthetic evaluation command, on a small configuration."""

import csv

import numpy as np
import pytest

from affordance_ros.synthetic import evaluation as ev

SMALL = [
    "--n-truths",
    "16",
    "--n-observations",
    "12",
    "--grid-size",
    "30",
    "--quiet",
    "--report-at",
    "1",
    "12",
]


def read_rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def run_small(tmp_path_factory):
    out = tmp_path_factory.mktemp("synthetic")
    assert ev.main(SMALL + ["--output-dir", str(out)]) == 0
    return out


def test_outputs_written(run_small):
    rows = read_rows(run_small / "fig9.csv")
    assert [r["domain"] for r in rows] == ["positions"] * 12 + ["orientations"] * 12
    for name in ("fig9.png", "fig7_examples.png"):
        assert (run_small / name).stat().st_size > 10_000


def test_fusion_learns_the_ground_truth(run_small):
    rows = read_rows(run_small / "fig9.csv")
    for domain in ("positions", "orientations"):
        r = [row for row in rows if row["domain"] == domain]
        f1 = np.array([float(x["f1_mean"]) for x in r])
        unc = np.array([float(x["uncertainty_mean"]) for x in r])
        assert f1[-1] > f1[0] + 0.2, domain
        # Dempster's rule never increases m(X) at a pose, so the mean cannot rise.
        assert np.all(np.diff(unc) <= 1e-12), domain
        assert unc[-1] < 1.0


def test_reproducible_with_seed(run_small, tmp_path):
    assert ev.main(SMALL + ["--output-dir", str(tmp_path)]) == 0
    assert (tmp_path / "fig9.csv").read_text() == (run_small / "fig9.csv").read_text()
    assert ev.main(SMALL + ["--output-dir", str(tmp_path), "--seed", "5"]) == 0
    assert (tmp_path / "fig9.csv").read_text() != (run_small / "fig9.csv").read_text()


def test_f1_scores_by_hand():
    gt = np.array([[1, 1, 0, 0, 1]], dtype=bool)
    pred = np.array([[1, 0, 1, 0, 1]], dtype=bool)
    assert ev.f1_scores(pred, gt)[0] == pytest.approx(2 * 2 / (2 * 2 + 1 + 1))
    assert ev.f1_scores(np.zeros_like(pred), gt)[0] == 0.0


def test_ground_truths_are_half_plane_intersections():
    cfg = ev.Config(min_halfspaces=2, max_halfspaces=2)
    rng = np.random.default_rng(0)
    grid = ev.evaluation_grid(10.0, 50)
    points, normals = ev.sample_halfspaces(rng, cfg, 10.0, grid)
    g = ev.truth(points, normals, grid)
    assert cfg.min_positive_fraction <= g.mean() <= 1 - cfg.min_positive_fraction
    # Convex: the midpoint of any two positives is positive.
    pos = grid[g]
    i, j = rng.integers(0, len(pos), size=(2, 200))
    assert np.all(ev.truth(points, normals, (pos[i] + pos[j]) / 2))


def test_orientation_domain_poses_are_unit_rotations():
    d = ev.Domain("orientations", np.pi / 2)
    pos, q = d.poses(ev.evaluation_grid(np.pi / 2, 10))
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    assert np.all(pos == 0)


def test_unknown_config_key_rejected(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("n_truths: 3\nsigma: 1\n")
    with pytest.raises(ValueError, match="unknown keys"):
        ev.Config.from_yaml(bad)
