from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cdm_planner"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/library", sorted(glob("library/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kuavo-cdm-mpc maintainers",
    maintainer_email="maintainers@kuavo-cdm-mpc.dev",
    description="Kinodynamic motion planner (paper Eq. 4-7) and the jump trajectory library.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "plan_library = cdm_planner.library:main",
            "planner_node = cdm_planner.planner_node:main",
            "supervisor_node = cdm_planner.supervisor_node:main",
        ]
    },
)
