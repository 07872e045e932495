"""Fixtures shared by the workspace-level tests."""

import pytest


@pytest.fixture(scope="session")
def library_25ms(tmp_path_factory):
    """A copy of the library with ``cdm_planner.jumps.CHAINED_25MS`` solved into it (what
    ``./kuavo plan-library --out DIR --extras chained_25ms --only …`` does; 3–4 min), once for
    the in-process and the node-graph tests of the 25 ms jumps."""
    import shutil

    from cdm_planner.jumps import CHAINED_25MS, LIBRARY
    from cdm_planner.library import TrajectoryLibrary, generate, source_library_dir

    directory = tmp_path_factory.mktemp("library_25ms") / "library"
    shutil.copytree(source_library_dir(), directory)
    names = tuple(s.name for s in CHAINED_25MS)
    generate(LIBRARY + CHAINED_25MS, directory, plots=False, log=lambda _: None, only=names)
    return TrajectoryLibrary.load(directory)
