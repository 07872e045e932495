from glob import glob

from setuptools import find_packages, setup

PACKAGE = "momentum_ik"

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
    description="Centroidal-momentum IK (Eq. 18-21), landing heuristic (Eq. 22) and whole-body controller.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "ik_node = momentum_ik.ik_node:main",
            "wbc_node = momentum_ik.wbc_node:main",
        ]
    },
)
