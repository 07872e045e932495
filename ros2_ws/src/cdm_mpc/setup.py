from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cdm_mpc"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["box_riccati.c"]},  # compiled at first use (cdm_mpc.box_riccati)
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kuavo-cdm-mpc maintainers",
    maintainer_email="maintainers@kuavo-cdm-mpc.dev",
    description="Real-time CDM-MPC with non-constant centroidal inertia (Eq. 8-17) and the SRBM-MPC baseline.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": ["mpc_node = cdm_mpc.mpc_node:main"]},
)
