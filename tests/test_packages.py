"""The ament_python packages are complete: package.xml format 3, markers, script dirs, entry points."""

import ast
import configparser
import importlib
import xml.etree.ElementTree as ET

import pytest

from workspace import PACKAGES, REPO_ROOT, SRC

ARCHITECTURE_CHAIN = ("kuavo_description", "cdm_planner", "cdm_mpc", "momentum_ik")


def setup_call(pkg: str) -> ast.Call:
    tree = ast.parse((SRC / pkg / "setup.py").read_text())
    return next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")


def console_scripts(pkg: str) -> list[str]:
    call = setup_call(pkg)
    kw = next(k for k in call.keywords if k.arg == "entry_points")
    return list(ast.literal_eval(kw.value)["console_scripts"])


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml(pkg):
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.find("export/build_type").text == "ament_python"
    assert root.findtext("license")


@pytest.mark.parametrize("pkg", PACKAGES)
def test_resource_marker_and_setup_cfg(pkg):
    assert (SRC / pkg / "resource" / pkg).is_file()
    cfg = configparser.ConfigParser()
    cfg.read(SRC / pkg / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{pkg}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_entry_points_resolve_and_are_installed(pkg):
    for spec in console_scripts(pkg):
        name, target = (s.strip() for s in spec.split("="))
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func)), spec
        installed = REPO_ROOT / "ros2_ws" / "install" / pkg / "lib" / pkg / name
        assert installed.is_file(), f"{installed} missing: is the workspace built?"


def test_dependency_direction():
    """description <- planner <- mpc <- ik; the sim bridge depends only on the description."""

    def deps(pkg):
        root = ET.parse(SRC / pkg / "package.xml").getroot()
        return {e.text for e in root if e.tag.endswith("depend")}

    for i, pkg in enumerate(ARCHITECTURE_CHAIN):
        later = set(ARCHITECTURE_CHAIN[i + 1 :]) | {"kuavo_sim_bridge", "kuavo_bringup"}
        assert not deps(pkg) & later, f"{pkg} depends on a later package: {deps(pkg) & later}"
    assert deps("kuavo_sim_bridge") & set(PACKAGES) == {"kuavo_description"}


def _cells(line: str) -> int:
    """Cells of a Markdown table row (escaped pipes, ``\\|``, are text)."""
    return len(line.replace("\\|", "").strip().strip("|").split("|"))


def test_markdown_tables_have_as_many_cells_in_every_row_as_in_their_header():
    """GitHub renders a table whose separator row has another number of cells than its header
    as plain text (two of README's did); a row with more cells loses the extra ones."""
    import re

    documents = [REPO_ROOT / "README.md", *sorted(SRC.glob("*/README.md")), *sorted((REPO_ROOT / "docs").rglob("*.md"))]
    separator = re.compile(r"\|(\s*:?-+:?\s*\|)+")
    bad = []
    for path in documents:
        lines = path.read_text().splitlines()
        for i in range(1, len(lines)):
            if not (separator.fullmatch(lines[i].strip()) and lines[i - 1].startswith("|")):
                continue
            width = _cells(lines[i - 1])
            j = i
            while j < len(lines) and lines[j].startswith("|"):
                if _cells(lines[j]) != width:
                    bad.append(f"{path.relative_to(REPO_ROOT)}:{j + 1}: {_cells(lines[j])} cells, header {width}")
                j += 1
    assert not bad, "\n".join(bad)
