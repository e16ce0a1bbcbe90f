"""
ament_python build of affordance_ros.

Every executable that ``ros2 run affordance_ros <exe>`` should find is listed
in CONSOLE_SCRIPTS; tests read this list to check each one after a colcon
build, so keep new executables here.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "affordance_ros"

CONSOLE_SCRIPTS = [
    "primitive_extractor = affordance_ros.nodes.primitive_extractor:main",
    "belief_evaluator = affordance_ros.nodes.belief_evaluator:main",
    "evidence_fusion = affordance_ros.nodes.evidence_fusion:main",
    "render_beliefs = affordance_ros.nodes.render_beliefs:main",
    "pybullet_bridge = affordance_ros.nodes.pybullet_bridge:main",
    "validation_executor = affordance_ros.nodes.validation_executor:main",
    "bag_recorder = affordance_ros.nodes.bag_recorder:main",
    "bag_player = affordance_ros.nodes.bag_player:main",
    "pcd_publisher = affordance_ros.nodes.pcd_publisher:main",
    "pilot_console = affordance_ros.nodes.pilot_console:main",
    "run_graph = affordance_ros.graph.cli:main",
    "lifecycle_manager = affordance_ros.nodes.lifecycle_manager:main",
    "synthetic_evaluation = affordance_ros.synthetic.evaluation:main",
    "benchmark_core = affordance_ros.bench.core:main",
    "benchmark_perception = affordance_ros.bench.perception:main",
    "benchmark_sim = affordance_ros.bench.sim:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # Robot models and other data that travel with the Python package.
    package_data={PACKAGE: ["robot/models/*.urdf", "robot/models/**/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (
            f"share/{PACKAGE}/config",
            glob("config/*.yaml")
            + glob("config/*.rviz")
            + glob("config/*.npz")
            + glob("config/*.xml"),
        ),
        (f"share/{PACKAGE}/msg_defs", glob("msg_defs/*")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        # The pilot page, when scripts/setup_env.sh has built it (npm, pinned in
        # web/package-lock.json).
        (f"share/{PACKAGE}/web/dist", glob("web/dist/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="affordance_ros developers",
    maintainer_email="affordance-ros@example.com",
    description="Affordance belief functions, evidence fusion and validation for humanoid robots",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
