from glob import glob

from setuptools import find_packages, setup

PACKAGE = "kuavo_description"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/urdf", sorted(glob("urdf/*"))),
        (f"share/{PACKAGE}/mjcf", sorted(glob("mjcf/*"))),
        (f"share/{PACKAGE}/config", sorted(glob("config/*"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kuavo-cdm-mpc maintainers",
    maintainer_email="maintainers@kuavo-cdm-mpc.dev",
    description="KUAVO robot model: Table I parameters, generated URDF + MJCF, loaders, k_xi calibration.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "calibrate = kuavo_description.calibration:main",
            "description_node = kuavo_description.description_node:main",
            "generate_model = kuavo_description.model_builder:main",
        ]
    },
)
