"""ament_python package: colcon build / ros2 run on a ROS 2 Jazzy install, pip install elsewhere.

ROS client libraries are deliberately not in install_requires: on a ROS install they come from
/opt/ros/jazzy; in the project's venv from requirements-ros.txt (see README).
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "clutch_damper_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={package_name: ["fmu/native/*.c"]},  # the FMU's binary, compiled where the FMU is built
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/config/profiles", glob("config/profiles/*")),
        ("share/" + package_name + "/config/studies", glob("config/studies/*")),
        ("share/" + package_name + "/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "numba", "pyyaml", "matplotlib", "mcap", "zstandard", "rerun-sdk",
                      "pyarrow", "dask", "distributed", "pythonfmu", "pythonfmu3"],
    zip_safe=False,
    maintainer="clutch_damper_ros maintainers",
    maintainer_email="maintainers@users.noreply.clutchdamperros.example",
    description="Discrete arc-spring clutch damper in a 6-DOF powertrain, for ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "clutch-damper = clutch_damper_ros.cli:main",
            "damper_node = clutch_damper_ros.ros.node:main",
            "driveline_controller = clutch_damper_ros.ros.controller_node:main",
        ],
    },
)
