"""The committed URDF/MJCF are what the generator makes, in Menagerie/REP 120 shape."""

import xml.etree.ElementTree as ET

import pytest

from kuavo_description import model_builder
from kuavo_description.model import package_share_dir
from kuavo_description.parameters import KUAVO

PACKAGE_SOURCE = model_builder.Path(model_builder.__file__).resolve().parents[1]


@pytest.mark.parametrize("rel", sorted(model_builder.generated_files()))
def test_committed_files_are_generated(rel):
    committed = (PACKAGE_SOURCE / rel).read_text()
    assert committed == model_builder.generated_files()[rel], (
        f"{rel} is stale: run `./kuavo generate-model` (then `./kuavo calibrate`)"
    )


def test_check_mode_detects_a_stale_file(tmp_path):
    for rel, text in model_builder.generated_files().items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert model_builder.main(["--package-dir", str(tmp_path), "--check"]) == 0
    (tmp_path / "mjcf/kuavo.xml").write_text("<mujoco/>")
    assert model_builder.main(["--package-dir", str(tmp_path), "--check"]) == 1


def test_installed_share_has_the_model():
    share = package_share_dir()
    for rel in ("urdf/kuavo.urdf", "mjcf/kuavo.xml", "mjcf/scene.xml", "config/inertia_calibration.yaml"):
        assert (share / rel).is_file(), rel


def test_mjcf_menagerie_conventions():
    root = ET.fromstring(model_builder.build_mjcf())
    classes = {d.get("class") for d in root.iter("default") if d.get("class")}
    assert {"kuavo", "visual", "collision", "foot_contact"} <= classes
    joints = [j.get("name") for j in root.find("worldbody").iter("joint")]
    motors = root.find("actuator").findall("motor")
    assert [m.get("name") for m in motors] == list(KUAVO.leg_joint_names) == joints
    assert all(m.get("joint") == m.get("name") for m in motors)
    key = root.find("keyframe/key")
    assert key.get("name") == "home"
    sites = {s.get("name") for s in root.iter("site")}
    assert {"imu", "l_sole", "r_sole", "l_heel", "l_toe", "r_heel", "r_toe"} <= sites
    assert root.find("worldbody/body").get("name") == "base_link"
    scene = ET.fromstring(model_builder.build_scene())
    assert scene.find("include").get("file") == "kuavo.xml"
    assert scene.find("worldbody/geom").get("type") == "plane"
    assert scene.find("worldbody/light") is not None


def test_mjcf_torque_and_joint_limits_follow_table_i():
    root = ET.fromstring(model_builder.build_mjcf())
    by_class = {d.get("class"): d for d in root.iter("default")}
    for joint in KUAVO.joints:
        cls = by_class[joint.name]
        lo, hi = map(float, cls.find("joint").get("range").split())
        assert (lo, hi) == (joint.lower, joint.upper)
        assert cls.find("motor").get("ctrlrange") == f"{-joint.peak_torque!r} {joint.peak_torque!r}"
        assert cls.find("joint").get("actuatorfrcrange") == cls.find("motor").get("ctrlrange")


def test_urdf_rep120_frames_and_limits():
    root = ET.fromstring(model_builder.build_urdf())
    links = {link.get("name") for link in root.iter("link")}
    assert {"base_link", "imu_link", "l_sole", "r_sole", "l_heel", "l_toe", "r_heel", "r_toe"} <= links
    revolute = {j.get("name"): j for j in root.iter("joint") if j.get("type") == "revolute"}
    assert sorted(revolute) == sorted(KUAVO.leg_joint_names)
    for side in "lr":
        for joint in KUAVO.joints:
            limit = revolute[f"{side}_{joint.name}"].find("limit")
            assert float(limit.get("effort")) == joint.peak_torque
            assert float(limit.get("lower")) == joint.lower
