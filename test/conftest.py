"""Session-wide settings: an isolated ROS domain for every test run."""

import os

import pytest
from hypothesis import HealthCheck, settings

# No per-example deadline and no "input generation is slow" health check: both are wall-clock
# thresholds, CI machines are shared and timings are not what these tests check (a loaded run
# failed a test after 42 s for one input).
settings.register_profile(
    "affordance_ros",
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("affordance_ros")


@pytest.fixture(scope="session", autouse=True)
def ros_domain():
    from domain_coordinator import domain_id

    with domain_id() as did:
        old = os.environ.get("ROS_DOMAIN_ID")
        os.environ["ROS_DOMAIN_ID"] = str(did)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        yield did
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


def pytest_addoption(parser):
    parser.addoption(
        "--shuffle",
        type=int,
        default=None,
        metavar="SEED",
        help=(
            "run the collected tests in a random order drawn from SEED (checks order independence)"
        ),
    )


# The slowest test files, slowest first (seconds of a 2-worker run of 21 Dec, under load). With
# pytest-xdist's ``--dist loadfile`` (scripts/test.sh) a worker takes the next file in collection
# order when it is free, so starting with the long files keeps both workers busy to the end
# instead of leaving one long file running alone. Only the order changes; --shuffle replaces it.
SLOW_FILES = [
    "test_bag_replay.py",  # 251 s
    "test_across_hosts.py",  # 247 s
    "test_node_validation_executor.py",  # 217 s
    "test_physical_truth.py",  # 158 s
    "test_validation_core.py",  # 128 s
    "test_pilot_page.py",  # 97 s
    "test_sim_physics.py",  # 90 s
    "test_node_pybullet_bridge.py",  # 85 s
    "test_node_primitive_extractor.py",  # 81 s
    "test_lint.py",  # 68 s
    "test_pull.py",  # 81 s (one process, 23 Dec, load 7)
    "test_path_check.py",  # 61 s (one process, 21 Dec, load 5)
    "test_evidence_anchor.py",  # 110 s (one process, 24 Dec, load 6.5)
    "test_nodes_evaluator_fusion.py",  # 48 s
]


def pytest_collection_modifyitems(config, items):
    seed = config.getoption("--shuffle")
    if seed is not None:
        import random

        random.Random(seed).shuffle(items)
        return
    rank = {name: i for i, name in enumerate(SLOW_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


def pytest_report_header(config):
    seed = config.getoption("--shuffle")
    return None if seed is None else f"test order shuffled with seed {seed}"
