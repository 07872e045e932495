"""Menagerie-style model checks in MuJoCo."""

import mujoco
import numpy as np

from kuavo_description.model import load_kuavo


def test_random_torques_for_one_second_raise_no_warning():
    kuavo = load_kuavo()
    model = kuavo.mj_model
    data = kuavo.create_mj_data("home")
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(round(1.0 / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning), [
        (mujoco.mjtWarning(i).name, w.number) for i, w in enumerate(data.warning) if w.number
    ]
    assert np.all(np.isfinite(data.qpos))


def test_home_keyframe_touches_the_floor_with_heel_and_toe():
    """At the home keyframe the four contact spheres rest on z = 0 (to 0.1 mm)."""
    kuavo = load_kuavo()
    data = kuavo.create_mj_data("home")
    z = data.site_xpos[kuavo.contact_site_ids][:, 2]
    np.testing.assert_allclose(z, 0.0, atol=1e-4)
