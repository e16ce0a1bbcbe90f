"""The physical-truth sample: stratification, the weighted F1 estimate and its interval (no simulator)."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.experiments.physical_truth import f1_with_interval, score, stratified_sample, weighted_f1
from affordance_ros.experiments.scoring import f1


def grid(ids, v):
    n = len(ids)
    poses = PoseGrid.create(np.zeros((n, 3)), np.tile([0, 0, 0, 1.0], (n, 1)), ids)
    b = np.clip(2 * np.asarray(v) - 1, 0, 1)
    d = np.clip(1 - 2 * np.asarray(v), 0, 1)
    return BeliefGrid(poses, b, d, 1 - b - d)


def test_every_stratum_is_sampled_and_the_rest_goes_by_size():
    ids = np.array([1] * 100 + [2] * 10 + [3] * 3)
    v = np.array([0.8] * 60 + [0.2] * 40 + [0.9] * 10 + [0.1] * 3)
    g = grid(ids, v)
    s = stratified_sample(g, [1, 2, 3], 40, 4, np.random.default_rng(0))
    rows = np.array([r for r, _ in s])
    assert len(set(rows.tolist())) == len(rows)                            # without replacement
    strata = {(int(ids[r]), bool(g.decision[r] > 0.5)) for r in rows}
    assert strata == {(1, True), (1, False), (2, True), (3, False)}        # every non-empty stratum
    sizes = dict(((int(ids[r]), bool(g.decision[r] > 0.5)), n) for r, n in s)
    assert sizes == {(1, True): 60, (1, False): 40, (2, True): 10, (3, False): 3}
    count = {k: sum(1 for r, _ in s if (int(ids[r]), bool(g.decision[r] > 0.5)) == k) for k in sizes}
    assert count[(3, False)] == 3 and count[(2, True)] >= 4                # small strata: all, or the minimum
    assert count[(1, True)] > count[(1, False)] > count[(2, True)]         # the rest in proportion to size
    assert abs(len(s) - 40) <= len(sizes)


@settings(max_examples=60)
@given(st.lists(st.tuples(st.booleans(), st.booleans(), st.integers(1, 4)), min_size=1, max_size=30))
def test_weighted_f1_is_f1_of_the_rows_repeated_by_weight(rows):
    pred = np.array([r[0] for r in rows])
    truth = np.array([r[1] for r in rows])
    w = np.array([r[2] for r in rows], dtype=float)
    rep = np.repeat(np.arange(len(rows)), w.astype(int))
    assert np.isclose(weighted_f1(pred, truth, w), f1(pred[rep], truth[rep]))


def test_interval_brackets_the_estimate_and_shrinks_with_samples():
    rng = np.random.default_rng(1)

    def width(n):
        truth = rng.random(n) < 0.5
        pred = np.where(rng.random(n) < 0.8, truth, ~truth)
        est, lo, hi = f1_with_interval(pred, truth, np.zeros(n, int), np.ones(n), resamples=500)
        assert lo <= est <= hi
        return hi - lo

    assert width(1000) < width(40)


def test_score_reads_the_stored_columns():
    rows = [{"primitive_id": "1", "predicted": "1", "stratum_size": "10", "physical": "1", "geometric": "1"},
            {"primitive_id": "1", "predicted": "1", "stratum_size": "10", "physical": "0", "geometric": "1"},
            {"primitive_id": "1", "predicted": "0", "stratum_size": "30", "physical": "1", "geometric": "0"}]
    s = score(rows)
    # weights 5, 5, 30: tp 5, fp 5, fn 30 -> F1 = 10 / 45 physically; geometrically tp 10 -> F1 1
    assert np.isclose(s["physical"][0], 10 / 45) and np.isclose(s["geometric"][0], 1.0)
    assert s["holding"] == 2 and s["strata"] == 2
