"""Every stored library trajectory satisfies Eq. (5)-(6), the limits and its targets; a stale library is refused."""

import shutil

import numpy as np
import pytest
import yaml

from cdm_planner.jumps import LIBRARY, JumpSpec
from cdm_planner.kinodynamic import GRAVITY, PlannerConfig
from cdm_planner.library import INDEX_FILE, LibraryError, TrajectoryLibrary, source_library_dir
from cdm_planner.verification import verify
from kuavo_description.model import load_kuavo, tilt_deg

CONFIG = PlannerConfig()
RESIDUAL = 1e-6


@pytest.fixture(scope="module")
def library():
    return TrajectoryLibrary.load(source_library_dir())


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_library_holds_every_jump_of_the_config(library):
    assert library.names == tuple(s.name for s in LIBRARY)
    for entry, spec in zip(library.entries, LIBRARY, strict=True):
        assert entry.spec == spec
        assert entry.solver["status"] == "Solve_Succeeded"


@pytest.mark.parametrize("name", [s.name for s in LIBRARY])
def test_entry_satisfies_the_constraints_and_meets_its_target(library, kuavo, name):
    tr = library.trajectory(name)
    v = verify(tr, kuavo, CONFIG)
    print(f"\n{name}: {v.as_dict()}")
    for residual in (
        "linear_dynamics",
        "angular_dynamics",
        "integration",
        "configuration",
        "momentum",
        "com",
        "contact_points",
    ):
        assert getattr(v, residual) <= RESIDUAL, residual
    assert v.stance_slip <= RESIDUAL  # (5d): stance points neither slide nor leave the ground
    assert v.flight_force <= RESIDUAL and v.pyramid <= 1e-9
    # Bounds hold to IPOPT's bound relaxation (1e-8 relative, β is scaled by the weight m g ≈ 338 N).
    assert v.friction <= 1e-5 and v.beta_negative <= 1e-5 and v.force_limit <= 1e-5
    assert v.xi_margin <= 1e-6 and v.joint_limit <= 1e-6 and v.quaternion_norm <= 1e-9
    assert v.torque_ratio <= CONFIG.torque_fraction + 1e-6  # Pinocchio RNEA, not the NLP's own model
    spec = tr.spec
    assert v.takeoff_velocity_error <= 0.02 * max(spec.takeoff_velocity_x, 0.1)
    if spec.apex_rise is not None:
        assert v.apex_rise_error <= 0.02 * spec.apex_rise


@pytest.mark.parametrize("name", [s.name for s in LIBRARY])
def test_the_takeoff_velocity_is_the_ballistic_one(library, name):
    """The takeoff knot pushes no more: the first flight interval is ballistic, so the targets
    set at the takeoff knot are what the jump flies with (forward_0.5 used to leave at 0.649 m/s)."""
    tr = library.trajectory(name)
    k, dt = tr.spec.takeoff_knot, tr.spec.dt
    assert np.abs(tr.f[k]).max() <= RESIDUAL
    np.testing.assert_allclose(tr.rd[k + 1] - tr.rd[k], [0.0, 0.0, -GRAVITY * dt], atol=1e-6)


@pytest.mark.parametrize(("name", "bound_deg"), [("in_place", 10.0), ("forward_0.5", 20.0), ("forward_1.0", 20.0)])
def test_the_torso_stays_near_level(library, kuavo, name, bound_deg):
    """Eq. (7)'s posture term on the torso orientation (``w_orientation``): without it the plans
    leaned the whole robot into the launch (19° in place, 49° at 1.0 m/s), which the IK and WBC
    do not follow. Measured with it: 8.8°, 10.2°, 17.7°."""
    tr = library.trajectory(name)
    assert tilt_deg(tr.q[:, 3:7]).max() <= bound_deg
    assert abs(verify(tr, kuavo, CONFIG).tilt - tilt_deg(tr.q[:, 3:7]).max()) < 1e-9


@pytest.mark.parametrize("name", [s.name for s in LIBRARY if s.max_tilt_deg is not None])
def test_the_tilt_bound_holds(library, kuavo, name):
    """:attr:`JumpSpec.max_tilt_deg`, a hard bound where the orientation cost alone let the torso
    swing (forward_2.0: −52° … +56°); the bound is active, so the plan reaches it."""
    tr = library.trajectory(name)
    tilt = verify(tr, kuavo, CONFIG).tilt
    # to IPOPT's bound relaxation (measured 2.3e-6° over for forward_2.0)
    assert tilt <= tr.spec.max_tilt_deg + 1e-4
    if name in ("forward_2.0", "chained_2.0", "chained_1.5_after_2.0"):
        # active where it was needed (measured 30.0°); the chained 0.5, 1.0 and 1.5 m/s jumps
        # stay below it (10.7°, 17.4°, 25.0°)
        assert tilt >= tr.spec.max_tilt_deg - 0.5


@pytest.mark.parametrize("name", [s.name for s in LIBRARY if s.max_angular_momentum is not None])
def test_the_angular_momentum_bound_holds(library, kuavo, name):
    """:attr:`JumpSpec.max_angular_momentum` on Pinocchio's centroidal momentum of the planned
    (q, q̇), not the NLP's h: the bound holds at every knot and is active in the launch, where
    the unbounded in_place_0.26 rose to 2.77 N·m·s of pitch momentum."""
    import pinocchio as pin

    tr = library.trajectory(name)
    data = kuavo.create_pin_data()
    h = np.array(
        [pin.computeCentroidalMomentum(kuavo.pin_model, data, q, v).angular for q, v in zip(tr.q, tr.v, strict=True)]
    )
    bound = tr.spec.max_angular_momentum
    assert np.abs(h).max() <= bound + 1e-6  # to IPOPT's bound relaxation
    launch = slice(0, tr.spec.takeoff_knot + 1)
    assert np.abs(h[launch]).max() >= bound - 1e-3


def test_a_jump_spec_refuses_a_bad_momentum_bound():
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="max_angular_momentum"):
            JumpSpec("x", max_angular_momentum=bad)


@pytest.mark.parametrize("name", [s.name for s in LIBRARY if s.sagittal])
def test_a_sagittal_jump_stays_in_the_plane(library, kuavo, name):
    """:attr:`JumpSpec.sagittal`: base on y = 0 without roll or yaw, CoM and contact points
    mirrored about the x-z plane (Pinocchio's kinematics, not the NLP's)."""
    import pinocchio as pin

    tr = library.trajectory(name)
    x, z = tr.q[:, 3], tr.q[:, 5]
    assert np.abs(tr.q[:, 1]).max() < 1e-9 and np.abs(x).max() < 1e-9 and np.abs(z).max() < 1e-9
    j = kuavo.pin_q_index
    np.testing.assert_allclose(tr.q[:, j[:5]], tr.q[:, j[5:]], atol=1e-9)
    data = kuavo.create_pin_data()
    for q in tr.q[::5]:
        pin.framesForwardKinematics(kuavo.pin_model, data, q)
        left, right = (
            np.array([data.oMf[int(i)].translation for i in ids])
            for ids in np.split(np.array(kuavo.contact_frame_ids), 2)
        )
        np.testing.assert_allclose(left * [1, -1, 1], right, atol=1e-9)
        assert abs(pin.centerOfMass(kuavo.pin_model, data, q)[1]) < 1e-9


def test_only_re_solves_the_named_entries(tmp_path):
    """``./kuavo plan-library --only NAME``: the other entries' files and rows stay as they were."""
    from cdm_planner import library as lib_module

    lib = copy_library(tmp_path)
    before = {p.name: p.read_bytes() for p in lib.glob("*.npz")}
    stored = TrajectoryLibrary.load(lib)
    name = LIBRARY[0].name  # no chained entry starts from it

    class Replay:  # stands in for IPOPT: returns the stored solution
        config = CONFIG
        kuavo = load_kuavo()

        def solve(self, spec):
            assert spec.name == name
            return stored.trajectory(name)

    lib_module.generate(LIBRARY, lib, planner=Replay(), plots=False, log=lambda _: None, only=(name,))
    after = TrajectoryLibrary.load(lib)
    assert after.names == stored.names
    for entry in after.entries:
        if entry.spec.name == name:  # re-written (the archive's time stamps differ), same arrays
            np.testing.assert_array_equal(after.trajectory(name).q, stored.trajectory(name).q)
        else:
            assert (lib / entry.file).read_bytes() == before[entry.file]
            assert entry.sha256 == stored.entry(entry.spec.name).sha256
    with pytest.raises(LibraryError, match="no library jump named nope"):
        lib_module.generate(LIBRARY, lib, planner=Replay(), plots=False, only=("nope",))
    # a chained entry solved from the touchdown of a re-solved one would be stale
    with pytest.raises(LibraryError, match=r"chained_0\.5 starts from forward_0\.5, which is re-solved"):
        lib_module.generate(LIBRARY, lib, planner=Replay(), plots=False, only=("forward_0.5",))


def test_a_jump_spec_refuses_a_bad_tilt_bound():
    from cdm_planner.jumps import JumpSpec

    for bad in (0.0, -5.0, 90.0, 120.0):
        with pytest.raises(ValueError, match="max_tilt_deg"):
            JumpSpec("bad", max_tilt_deg=bad)


def test_a_library_entry_starts_from_an_entry_listed_before_it(tmp_path):
    """At run time a chained plan may start from a plan of its own name (a run at one speed);
    in the library its start must be another entry, solved first. Refused before any solve."""
    from cdm_planner.jumps import FORWARD, JumpSpec
    from cdm_planner.library import generate

    own = JumpSpec("bounce", takeoff_velocity_x=1.0, launch_duration=0.3, start_from="bounce")
    early = JumpSpec("early", takeoff_velocity_x=1.0, launch_duration=0.3, start_from=FORWARD[0].name)
    for specs, name in (((FORWARD[0], own), "bounce"), ((early, FORWARD[0]), "early")):
        with pytest.raises(
            LibraryError, match=f"{name} starts from .*, which must be a library entry listed before it"
        ):
            generate(specs, tmp_path, plots=False, log=lambda *_: pytest.fail("solved before refusing"))
    assert not any(tmp_path.iterdir())


def test_a_chained_entry_is_seeded_with_the_jump_its_spec_names(tmp_path, monkeypatch):
    """``JumpSpec.guess_from``: the cold solve of a chained entry starts from the named jump
    from standing instead of the one nearest in velocity; one that is not a jump from standing
    listed before it is refused before any solve, and a kept entry seeded with a re-solved one
    is stale."""
    import dataclasses

    from cdm_planner import library as lib_module
    from cdm_planner.jumps import FORWARD

    stored = TrajectoryLibrary.load(source_library_dir())
    seeds = {}

    def record(planner, spec, before, seed):
        seeds[spec.name] = seed
        return dataclasses.replace(stored.trajectory("chained_1.0"), spec=spec)

    monkeypatch.setattr(lib_module, "solve_chained", record)
    chained = next(s for s in LIBRARY if s.name == "chained_1.0")
    for guess_from, expected in ((None, "forward_1.0"), ("forward_0.5", "forward_0.5")):
        spec = dataclasses.replace(chained, guess_from=guess_from)
        lib = copy_library(tmp_path / str(guess_from))
        specs_seeded = tuple(spec if s.name == "chained_1.0" else s for s in LIBRARY)
        lib_module.generate(specs_seeded, lib, plots=False, log=lambda _: None, only=("chained_1.0",))
        assert seeds.pop("chained_1.0").spec.name == expected
    assert TrajectoryLibrary.load(lib).entry("chained_1.0").spec.guess_from == "forward_0.5"  # in the index
    chained_05 = next(s for s in LIBRARY if s.name == "chained_0.5")
    for bad in ("chained_0.5", "forward_2.0", "nope"):  # chained, listed after it, unknown
        specs = (*FORWARD[:2], chained_05, dataclasses.replace(chained, guess_from=bad), FORWARD[3])
        with pytest.raises(LibraryError, match=f"seeded with {bad}, which must be a jump from standing listed before"):
            lib_module.generate(specs, tmp_path / "bad", plots=False, log=lambda *_: pytest.fail("solved"))
    assert not (tmp_path / "bad").exists()
    with pytest.raises(LibraryError, match=r"chained_1\.0 is seeded with forward_0\.5, which is re-solved"):
        lib_module.generate(specs_seeded, lib, plots=False, only=("forward_0.5", "chained_0.5"))


def test_index_records_what_the_arrays_show(library, kuavo):
    for entry in library.entries:
        stored = entry.torque_peak_ratio
        recomputed = verify(library.trajectory(entry.spec.name), kuavo, CONFIG).torque_ratio
        assert max(stored.values()) == pytest.approx(recomputed, abs=1e-4)


def copy_library(tmp_path):
    target = tmp_path / "library"
    shutil.copytree(source_library_dir(), target)
    return target


def test_a_changed_data_file_is_refused(tmp_path):
    lib = copy_library(tmp_path)
    path = lib / f"{LIBRARY[0].name}.npz"
    data = dict(np.load(path))
    data["r"] = data["r"] + 1e-3
    np.savez(path, **data)
    with pytest.raises(LibraryError, match="SHA-256"):
        TrajectoryLibrary.load(lib)


def test_another_planner_configuration_is_refused(tmp_path):
    with pytest.raises(LibraryError, match="another model or planner configuration"):
        TrajectoryLibrary.load(source_library_dir(), PlannerConfig(f_max=1500.0))


def test_another_format_version_is_refused(tmp_path):
    lib = copy_library(tmp_path)
    index = yaml.safe_load((lib / INDEX_FILE).read_text())
    index["format_version"] = 99
    (lib / INDEX_FILE).write_text(yaml.safe_dump(index))
    with pytest.raises(LibraryError, match="format version 99"):
        TrajectoryLibrary.load(lib)


def test_a_missing_library_says_how_to_make_one(tmp_path):
    with pytest.raises(LibraryError, match="plan-library"):
        TrajectoryLibrary.load(tmp_path)


def test_nearest_entry_is_of_the_same_kind(library):
    import dataclasses

    forward = next(s for s in LIBRARY if s.name == "forward_0.5")
    assert library.nearest(dataclasses.replace(forward, takeoff_velocity_x=1.3)).spec.name == "forward_1.5"
    assert library.nearest(dataclasses.replace(forward, takeoff_velocity_x=0.1)).spec.name == "forward_0.5"
    assert library.nearest(LIBRARY[0]).spec.name == LIBRARY[0].name
    # in place: the nearest apex rise, ties to the first listed (in_place 0.10 m, in_place_0.2 0.20 m,
    # in_place_0.24, in_place_0.26)
    rises = {0.11: "in_place", 0.15: "in_place", 0.16: "in_place_0.2", 0.21: "in_place_0.2", 0.23: "in_place_0.24"}
    rises |= {0.28: "in_place_0.26"}
    for rise, name in rises.items():
        assert library.nearest(dataclasses.replace(LIBRARY[0], apex_rise=rise)).spec.name == name, rise


def test_the_fingerprint_ignores_iteration_caps_only():
    from cdm_planner.library import fingerprint

    assert fingerprint(PlannerConfig(max_iter=7, warm_max_iter=3)) == fingerprint(PlannerConfig())
    assert fingerprint(PlannerConfig(position_integration="euler")) != fingerprint(PlannerConfig())
    assert fingerprint(PlannerConfig(f_max=1500.0)) != fingerprint(PlannerConfig())


@pytest.mark.parametrize("name", [s.name for s in LIBRARY if s.start_from is not None])
def test_a_chained_entry_starts_at_the_touchdown_of_its_entry(library, name):
    """:attr:`JumpSpec.start_from`: knot 0 is that entry's touchdown knot, configuration and
    velocity (the feet where it landed, moving), and the jump pushes from there."""
    tr = library.trajectory(name)
    before = library.trajectory(tr.spec.start_from)
    k = before.spec.touchdown_knot
    np.testing.assert_allclose(tr.q[0], before.q[k], atol=1e-9)
    np.testing.assert_allclose(tr.v[0], before.v[k], atol=1e-9)
    np.testing.assert_allclose(tr.rho[0], before.rho[k], atol=1e-9)
    assert tr.stance[0] and np.linalg.norm(tr.rd[0]) > 1.0  # on the ground, not standing still
    assert library.entry(name).spec.start_from == tr.spec.start_from


def test_extras_are_solved_only_into_a_library_of_their_own(tmp_path, capsys):
    """``./kuavo plan-library --extras NAME``: sets of jumps outside the library
    (:data:`cdm_planner.jumps.EXTRAS`), each starting from a library entry or an extra listed
    before it; refused without ``--out`` and onto the source library, whose entries are the
    library's alone (:func:`test_library_holds_every_jump_of_the_config`)."""
    from cdm_planner import library as lib_module
    from cdm_planner.jumps import EXTRAS

    for extras in EXTRAS.values():
        names = [s.name for s in LIBRARY]
        for spec in extras:
            assert spec.name not in names and spec.start_from in names, spec
            names.append(spec.name)
    assert lib_module.main(["--extras", "chained_25ms"]) == 2
    assert lib_module.main(["--extras", "chained_25ms", "--out", str(source_library_dir())]) == 2
    assert "--extras writes a library of its own" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        lib_module.main(["--extras", "nope", "--out", str(tmp_path)])
