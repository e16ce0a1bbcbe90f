"""
Evidence belongs to a map: journal records carry the map and the primitive.

evidence_fusion replays only its own map's records; the journal tool shows, clears and moves one
map's evidence.
"""

import numpy as np
import pytest

from affordance_ros.core.generalization import SelectiveObservation
from affordance_ros.evidence import journal as jmod
from affordance_ros.evidence.journal import Journal

from test_fusion_primitive_frame import (  # noqa: F401  (bar_visual, scene: fixtures)
    BAR,
    bar_visual,
    make_state,
    observation,
    reference_row,
    scene,
)


def obs(pid=3, b=1.0):
    return SelectiveObservation.create(
        [1.485, 2.0, 1.0], [0, 0, 0, 1], b, 1.0 - b, 0.8, 0.03, 0.39, primitive_id=pid
    )


def test_records_carry_the_map_and_old_records_are_the_unnamed_map(tmp_path):
    path = tmp_path / "j.jsonl"
    path.write_text(
        '{"seq":0,"affordance":"support","source":"","stamp":[0,0],"observations":[{"positions":'
        '[[0,0,1]],"quaternions":[[0,0,0,1]],"belief":1.0,"disbelief":0.0,"eta":0.5,'
        '"sigma_pos":0.5,'
        '"sigma_rot":0.4}]}\n'
    )  # written before records named their map
    j = Journal(path)
    j.append("g_prismatic", [obs()], map="kitchen")
    j.append("support", [obs(-1)], map="stepping")
    j.close()
    back = Journal(path)
    assert [r.map for r in back.records] == ["", "kitchen", "stepping"]
    assert [r.seq for r in back.of_map("kitchen")] == [1]
    assert (
        back.records[1].observations[0].primitive_id == 3
        and back.records[0].observations[0].primitive_id == -1
    )
    lines = jmod.summary(back.records)
    assert lines == [
        "map '': 1 record(s); support: 1",
        "map 'kitchen': 1 record(s); g_prismatic: 1; primitives [3]",
        "map 'stepping': 1 record(s); support: 1",
    ]


def test_the_tool_clears_and_moves_one_maps_evidence(tmp_path, capsys):
    path = tmp_path / "j.jsonl"
    j = Journal(path)
    for m in ("kitchen", "stepping", "kitchen"):
        j.append("g_prismatic", [obs()], map=m)
    j.close()
    assert jmod.main([str(path), "--move", "kitchen", "kitchen_b"]) == 0
    assert "moved 2 record(s)" in capsys.readouterr().out
    assert [r.map for r in Journal(path).records] == ["kitchen_b", "stepping", "kitchen_b"]
    assert jmod.main([str(path), "--clear", "stepping"]) == 0
    out = capsys.readouterr().out
    assert "cleared 1 record(s) of map 'stepping'" in out and "map 'kitchen_b': 2 record(s)" in out
    j = Journal(path)
    assert [(r.seq, r.map) for r in j.records] == [(0, "kitchen_b"), (2, "kitchen_b")]
    j.append(
        "g_prismatic", [obs()], map="kitchen_b"
    )  # appending after a rewrite goes on numbering
    j.close()
    assert [r.seq for r in Journal(path).records] == [0, 2, 3]
    assert jmod.main([str(tmp_path / "none.jsonl")]) == 1


@pytest.mark.ros
def test_a_restart_in_another_map_starts_from_visual_evidence(
    tmp_path, scene, bar_visual  # noqa: F811  (fixtures)
):
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import latched_qos
    from affordance_ros.ros_msgs.belief_grid import msg_to_grid

    from ros_harness import NodeProcess

    client, vm = bar_visual
    g = scene[0]["g_prismatic"]
    o = observation(g, reference_row(g))
    path = tmp_path / "journal.jsonl"
    j = Journal(path)
    j.append("g_prismatic", [o], map="kitchen")
    j.close()
    fusion = None
    topic = "/affordances/g_prismatic/belief"
    try:
        visual = vm.grid
        got = {}
        for map_id in ("stepping", "kitchen"):
            fusion = NodeProcess(
                "evidence_fusion",
                {"affordances": ["g_prismatic"], "map_id": map_id, "journal_path": str(path)},
                log_dir=tmp_path,
            )
            sub = client.subscribe(PointCloud2, topic, latched_qos())
            client.received[topic] = []
            client.spin_until(
                lambda: client.received[topic], 90, f"the joint belief in map {map_id}"
            )
            got[map_id] = msg_to_grid(client.received[topic][-1]).grid
            out = fusion.output()
            assert fusion.stop() == 0
            fusion = None
            client.node.destroy_subscription(sub)
            if map_id == "stepping":
                assert (
                    "restored 0 observation(s) from 0 record(s) of map 'stepping'; 1 record(s) of"
                    " other maps ('kitchen') kept, not replayed"
                    in out
                )
            else:
                assert "restored 1 observation(s) from 1 record(s) of map 'kitchen'" in out
        # another map: the visual evidence only (up to the float32 masses it crossed as)
        np.testing.assert_allclose(got["stepping"].belief, visual.belief, atol=1e-7)
        # its own map: the kitchen's grasp, replayed
        ref = make_state(scene, names=["g_prismatic"], kernel="isotropic")  # the node's default
        ref.add_observations("g_prismatic", [o])
        np.testing.assert_allclose(
            got["kitchen"].belief, ref.joint("g_prismatic").belief, atol=1e-6
        )
        on = g.poses.primitive_ids == BAR.id
        assert np.max(got["kitchen"].belief[on] - visual.belief[on]) > 0.3
        assert (
            [r.map for r in Journal(path).records]
            == ["kitchen"]
        )  # nothing was written or dropped
    finally:
        if fusion is not None:
            fusion.stop()
