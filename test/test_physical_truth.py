"""
The physical-truth sample.

Stratification, the weighted F1 estimate and its interval (no simulator).
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from affordance_ros.core.belief import BeliefGrid, PoseGrid
from affordance_ros.experiments.physical_truth import (
    f1_with_interval,
    score,
    stratified_sample,
    weighted_f1,
)
from affordance_ros.experiments.scoring import f1


def grid(ids, v):
    n = len(ids)
    pos = np.column_stack([0.1 * np.arange(n), np.zeros(n), np.zeros(n)])  # distinct positions
    poses = PoseGrid.create(pos, np.tile([0, 0, 0, 1.0], (n, 1)), ids)
    b = np.clip(2 * np.asarray(v) - 1, 0, 1)
    d = np.clip(1 - 2 * np.asarray(v), 0, 1)
    return BeliefGrid(poses, b, d, 1 - b - d)


def test_every_stratum_is_sampled_and_the_rest_goes_by_size():
    ids = np.array([1] * 100 + [2] * 10 + [3] * 3)
    v = np.array([0.8] * 60 + [0.2] * 40 + [0.9] * 10 + [0.1] * 3)
    g = grid(ids, v)
    s = stratified_sample(g, [1, 2, 3], 40, 4, np.random.default_rng(0))
    rows = np.array([r for r, _ in s])
    assert len(set(rows.tolist())) == len(rows)  # without replacement
    strata = {(int(ids[r]), bool(g.decision[r] > 0.5)) for r in rows}
    assert strata == {(1, True), (1, False), (2, True), (3, False)}  # every non-empty stratum
    sizes = dict(((int(ids[r]), bool(g.decision[r] > 0.5)), n) for r, n in s)
    assert sizes == {(1, True): 60, (1, False): 40, (2, True): 10, (3, False): 3}
    count = {
        k: sum(1 for r, _ in s if (int(ids[r]), bool(g.decision[r] > 0.5)) == k) for k in sizes
    }
    assert count[3, False] == 3 and count[2, True] >= 4  # small strata: all, or the minimum
    assert count[1, True] > count[1, False] > count[2, True]  # the rest in proportion to size
    assert len(s) == 40  # exactly the number asked for
    assert (
        len(stratified_sample(g, [1, 2, 3], 500, 4, np.random.default_rng(0))) == 113
    )  # or all there are


@settings(max_examples=60)
@given(
    st.lists(st.tuples(st.booleans(), st.booleans(), st.integers(1, 4)), min_size=1, max_size=30)
)
def test_weighted_f1_is_f1_of_the_rows_repeated_by_weight(rows):
    pred = np.array([r[0] for r in rows])
    truth = np.array([r[1] for r in rows])
    w = np.array([r[2] for r in rows], dtype=float)
    rep = np.repeat(np.arange(len(rows)), w.astype(int))
    assert np.isclose(weighted_f1(pred, truth, w), f1(pred[rep], truth[rep]))


def bootstrap_one_resample_at_a_time(pred, truth, stratum, weight, resamples, seed):
    """Return the bootstrap interval as a loop over resamples (the code before the arrays)."""
    rng = np.random.default_rng(seed)
    groups = [np.flatnonzero(stratum == s) for s in np.unique(stratum)]
    boot = np.empty(resamples)
    for b in range(resamples):
        idx = np.concatenate([rng.choice(g, size=len(g), replace=True) for g in groups])
        boot[b] = weighted_f1(pred[idx], truth[idx], weight[idx])
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return float(lo), float(hi)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.booleans(), st.booleans(), st.integers(0, 5), st.floats(0.1, 50.0)),
        min_size=1,
        max_size=60,
    ),
    st.integers(0, 2**31 - 1),
    st.integers(1, 60),
)
def test_interval_is_the_seeded_loop_over_resamples(rows, seed, resamples):
    """The array bootstrap draws what the loop over resamples drew: the same interval, exactly."""
    pred = np.array([r[0] for r in rows])
    truth = np.array([r[1] for r in rows])
    stratum = np.array([r[2] for r in rows])  # strata of one row included
    w = np.array([r[3] for r in rows])
    est, lo, hi = f1_with_interval(pred, truth, stratum, w, resamples=resamples, seed=seed)
    assert est == weighted_f1(pred, truth, w)
    assert (lo, hi) == bootstrap_one_resample_at_a_time(pred, truth, stratum, w, resamples, seed)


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
    rows = [
        {
            "primitive_id": "1",
            "predicted": "1",
            "stratum_size": "10",
            "physical": "1",
            "geometric": "1",
        },
        {
            "primitive_id": "1",
            "predicted": "1",
            "stratum_size": "10",
            "physical": "0",
            "geometric": "1",
        },
        {
            "primitive_id": "1",
            "predicted": "0",
            "stratum_size": "30",
            "physical": "1",
            "geometric": "0",
        },
    ]
    s = score(rows)
    # weights 5, 5, 30: tp 5, fp 5, fn 30 -> F1 = 10 / 45 physically; geometrically tp 10 -> F1 1
    assert np.isclose(s["physical"][0], 10 / 45) and np.isclose(s["geometric"][0], 1.0)
    assert s["holding"] == 2 and s["strata"] == 2


def test_grid_score_finds_the_sampled_poses_in_a_grid_and_scores_its_decisions():
    from affordance_ros.experiments.physical_truth import grid_score, sample_rows

    ids = np.array([1, 1, 2, 2])
    g = grid(ids, [0.9, 0.1, 0.8, 0.2])
    rows = []
    for r, (phys, size) in enumerate([(1, 10), (0, 10), (0, 5), (1, 5)]):
        rows.append({
            "primitive_id": str(ids[r]),
            "predicted": str(int(g.decision[r] > 0.5)),
            "stratum_size": str(size),
            "physical": str(phys),
            "geometric": "1",
            "x": str(0.1 * r),
            "y": "0",
            "z": "0",
            "qx": "0",
            "qy": "0",
            "qz": "0",
            "qw": "1",
        })
    np.testing.assert_array_equal(sample_rows(g, rows), [0, 1, 2, 3])
    s = grid_score(g, rows)
    # weights: strata (1, a+), (1, a-), (2, a+), (2, a-) one pose each: 10, 10, 5, 5 -> tp 10, fp
    # 5, fn 5
    assert np.isclose(s["f1_physical"], 20 / 30) and s["sample_unmatched"] == 0
    g2 = grid(ids, [0.9, 0.1, 0.2, 0.8])  # a belief that learned: row 2 no, row 3 yes
    assert np.isclose(grid_score(g2, rows)["f1_physical"], 1.0)
    rows[1]["x"] = "0.11"  # 1 cm off: still its grid pose
    assert sample_rows(g, rows)[1] == 1
    rows[0]["x"] = "5"  # a pose the grid does not have: predicted no
    assert sample_rows(g, rows)[0] == -1 and grid_score(g, rows)["sample_unmatched"] == 1


def test_the_judge_sees_the_hand_on_the_true_bar_and_not_beside_it():
    """
    Grasps executed as the command does.

    Where the fingers stop on a handle, hand links touch the true bar; 15 cm out along the approach
    the hand closes on air and nothing touches it.
    """
    from affordance_ros.affordances.hierarchy import Hierarchy
    from affordance_ros.core import quaternion as quat
    from affordance_ros.experiments.physical_truth import MIN_LINKS, _grasp, is_held
    from affordance_ros.sim import SimWorld
    from affordance_ros.sim.ground_truth import G_PRISMATIC

    w = SimWorld("armar3", "kitchen", camera={"width": 16, "height": 12})
    gt = w.ground_truth()
    w.close()
    prims = [p.primitive for p in gt.primitives]
    by_id = {p.id: p for p in prims}
    h = Hierarchy.from_yaml()
    g = h.evaluate(h.sample(prims), only={"g_prismatic"})["g_prismatic"]
    reachable = [a.primitive_id for a in gt.affordances if a.affordance == G_PRISMATIC and a.value]
    held = None
    for pid in reachable[:4]:  # the best-believed grasp of a few reachable handles
        rows = np.flatnonzero(g.poses.primitive_ids == pid)
        r = int(rows[np.argmax(g.belief[rows])])
        bar = next(p for p in gt.primitives if p.id == pid)
        job = (
            r,
            "kitchen",
            "armar3",
            None,
            g.poses.positions[r, 0],
            g.poses.quaternions[r, 0],
            by_id[pid],
            prims,
            (bar.object, bar.part),
            "pregrasp",
        )
        _, reason, _, links, _, path = _grasp(job)
        if reason == "holding":
            held = job
            break
    assert held is not None, "no best-believed grasp held"
    assert links >= MIN_LINKS and is_held(reason, links)
    assert path in ("direct", "detour") or path.startswith("refused: ")
    # the executor's whole experiment, from the home posture, holds the same bar
    _, reason, _, links, _, _ = _grasp(held[:-1] + ("executor",))
    assert reason == "holding" and is_held(reason, links)
    row, pos, q, prim, part = held[0], held[4], held[5], held[6], held[8]
    air = pos - 0.15 * quat.to_matrix(q)[:, 2]
    job = (row, "kitchen", "armar3", None, air, q, prim, prims, part, "pregrasp")
    _, reason, _, links, _, _ = _grasp(job)
    assert reason == "closed_on_air" and links == 0 and not is_held(reason, links)


def test_an_arm_put_inside_furniture_is_in_collision_and_one_in_free_space_is_not():
    """The judge's check of the pre-grasp: a robot teleported into a base unit penetrates it."""
    from affordance_ros.experiments.physical_truth import penetrated
    from affordance_ros.sim import SimWorld

    w = SimWorld("armar3", "kitchen", camera={"width": 16, "height": 12})
    try:
        assert penetrated(w) == []  # the start pose is free
        name = next(n for n in w.scene.bodies if n.startswith("base_unit"))
        lo, hi = w.p.getAABB(w.scene.bodies[name], physicsClientId=w.client)
        w.reset_base((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0)
        assert name in penetrated(w)
        w.reset_base(*w.start_pose)
        assert penetrated(w) == []
    finally:
        w.close()


def test_the_executor_reading_of_a_sample_row():
    """Refused paths and missing readings are no evidence; details are cut off."""
    from affordance_ros.experiments.strategies import READING, executor_reading

    row = {"outcome": "holding", "executor_path": "refused: path to pre-grasp blocked by 3"}
    assert executor_reading(row) == "refused" and "refused" not in READING
    assert executor_reading({"outcome": "holding", "executor_path": "detour"}) == "holding"
    assert executor_reading({"outcome": "unreachable (no approach path)"}) == "unreachable"
    assert executor_reading({"outcome": "aborted: timed out waiting for x"}) == "aborted"
    assert executor_reading({"outcome": "pre-grasp in collision (wall)"}) not in READING


def test_the_parameter_sweep_scores_each_rules_grid_and_holds_out_half_the_handles():
    """
    The sweep's grids are the hierarchy's with one parameter changed, scored on the stored sample.

    The held-out half is disjoint from the half the value was chosen on, and its score is the
    chosen grid's on those handles alone.
    """
    from affordance_ros.affordances.hierarchy import Hierarchy
    from affordance_ros.experiments.physical_truth import grid_score, read_sample
    from affordance_ros.experiments.visual import primitives_from_bag
    from affordance_ros.experiments.visual_fit import grids, holdout, subset, sweep

    perceived = primitives_from_bag("bags/kitchen_armar3")
    rows = read_sample("data/physical_truth/kitchen_seed0.csv")
    h = Hierarchy.from_yaml()
    default = h.affordances["g_prismatic"].params["align_sigma"]
    g = h.evaluate(h.sample(perceived), only={"g_prismatic"})["g_prismatic"]
    evaluated = grids(perceived, "align_sigma", [default, default * 4])
    same, wide = sweep(evaluated, rows)
    assert np.array_equal(same["grid"].belief, g.belief)
    assert same["f1_physical"] == grid_score(g, rows)["f1_physical"]
    # four times the spread accepts the grid's poses 22.5 deg off the bar's normal too
    assert np.sum(wide["grid"].decision > 0.5) > np.sum(g.decision > 0.5)
    best, held, baseline, (fit, test) = holdout(evaluated, rows, 3)
    handles = {int(r["primitive_id"]) for r in rows}
    assert not set(fit) & set(test) and set(fit) | set(test) == handles
    on_fit = sweep(evaluated, subset(rows, fit))
    assert best["f1_physical"] == max(r["f1_physical"] for r in on_fit)
    assert held == grid_score(best["grid"], subset(rows, test))
    assert baseline == grid_score(g, subset(rows, test))  # the first value: the configured one
