"""Session-wide settings: an isolated ROS domain for every test run."""

import os

import pytest
from hypothesis import settings

# No per-example deadline: CI machines are shared and timings are not what these tests check.
settings.register_profile("affordance_ros", deadline=None, print_blob=True)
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


def pytest_collection_modifyitems(config, items):
    seed = config.getoption("--shuffle")
    if seed is not None:
        import random

        random.Random(seed).shuffle(items)


def pytest_report_header(config):
    seed = config.getoption("--shuffle")
    return None if seed is None else f"test order shuffled with seed {seed}"
