from glob import glob

from setuptools import find_packages, setup

PACKAGE = "kuavo_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/scenarios", glob("scenarios/*.yaml")),
        (f"share/{PACKAGE}/foxglove", glob("foxglove/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="kuavo-cdm-mpc maintainers",
    maintainer_email="maintainers@kuavo-cdm-mpc.dev",
    description="Command line, demo, graph runner and review tools of the kuavo-cdm-mpc workspace.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": []},
)
