"""srms: exact vibration analysis and flexible-dynamics simulation of the SRMS.

Builds both ways: `colcon build` (ament_python, on a ROS 2 Jazzy install) and
`pip install -e .` (with the ROS wheels from the `ros-wheels` extra).
"""
from glob import glob

from setuptools import find_packages, setup

package_name = "srms_modal_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["srms_core", "srms_core.*", "srms_modal_ros", "srms_modal_ros.*"]),
    package_dir={"": "."},  # a flat layout: `pip install -e` then extends sys.path, without a warning
    package_data={"srms_core": ["data/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml", "LICENSE"]),
        ("share/" + package_name + "/config", glob("srms_core/data/*.yaml")),
        ("share/" + package_name + "/msg_docs", glob("msg_docs/*.md")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/urdf", glob("urdf/*.urdf")),
    ],
    python_requires=">=3.10",
    # ROS packages are deliberately absent: on a ROS install they come from
    # /opt/ros (rosdep, package.xml); here from the `ros-wheels` extra.
    install_requires=["setuptools", "numpy", "scipy", "PyYAML"],
    extras_require={
        "ros-wheels": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        # dask: the sweep's 2-worker test; sympy: the symbolic oracle (test/symbolic_oracle.py)
        "test": ["pytest", "pytest-timeout", "hypothesis", "dask[distributed]", "sympy"],
        "plots": ["matplotlib"],
        # compiled inertia kernel and Newton loop of the simulator (optional: the numpy
        # path gives the same results, bench/bench_simulate.py measures the gain)
        "fast": ["numba"],
        "scale": ["dask[distributed]"],  # sweep --scheduler processes|ADDRESS
        # bench/bench_exudyn.py only: the flexible-multibody code srms is timed against
        "bench": ["exudyn==1.13.6"],
    },
    zip_safe=True,
    maintainer="srms developers",
    maintainer_email="srms@example.invalid",
    description="Exact modal analysis and reduced flexible dynamics of the SRMS, with ROS 2 nodes",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "srms = srms_core.__main__:main",
            "srms_modal_node = srms_modal_ros.node_main:modal_main",
            "srms_sim_node = srms_modal_ros.node_main:sim_main",
            "srms-query = srms_modal_ros.query:main",
        ],
    },
)
