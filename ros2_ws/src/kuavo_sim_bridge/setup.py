from glob import glob

from setuptools import find_packages, setup

PACKAGE = "kuavo_sim_bridge"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kuavo-cdm-mpc maintainers",
    maintainer_email="maintainers@kuavo-cdm-mpc.dev",
    description="MuJoCo simulation standing in for the KUAVO hardware, sensor noise, disturbances, bag recorder.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "estimator_node = kuavo_sim_bridge.estimator_node:main",
            "hold_controller_node = kuavo_sim_bridge.hold_controller_node:main",
            "recorder_node = kuavo_sim_bridge.recorder_node:main",
            "sim_node = kuavo_sim_bridge.sim_node:main",
        ]
    },
)
