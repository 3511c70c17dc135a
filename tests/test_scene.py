"""The generated MJCF: named elements, committed files up to date, assets in the package."""

import mujoco
import numpy as np
import pytest

from mjdrive import assets, scene
from mjdrive.track import load_track


@pytest.mark.parametrize("name", ["paper", "oval"])
def test_committed_track_mjcf_is_regenerated_identically(name):
    committed = assets.track_xml(name).read_text()
    assert scene.track_mjcf(load_track(name)) == committed, (
        f"models/tracks/{name}.xml is stale: run `mjdrive-make-track {name}`"
    )


def test_model_has_named_elements():
    xml, model_assets = scene.get_model_and_assets("paper")
    model = mujoco.MjModel.from_xml_string(xml, model_assets)
    for i in range(8):
        assert model.sensor(f"range_{i}").type == mujoco.mjtSensor.mjSENS_RANGEFINDER
        assert model.site(f"range_{i}").id >= 0
    for name in ("top", "chase"):
        assert model.camera(name).id >= 0
    assert model.body("car").id > 0
    assert model.geom("wall_left_0").id >= 0 and model.geom("wall_right_0").id >= 0
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.key("start").id == 0 and model.nkey > 10
    # Straight runs are merged into single boxes: far fewer walls than centerline vertices x2.
    n_walls = sum(1 for i in range(model.ngeom) if model.geom(i).name.startswith("wall_"))
    assert n_walls < 2 * len(load_track("paper").centerline)


def test_generated_model_for_a_user_track_loads():
    theta = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    from mjdrive.track import Track

    track = Track.from_points(np.stack([25 * np.cos(theta), 15 * np.sin(theta)], 1), 4.0)
    xml, model_assets = scene.get_model_and_assets(track)
    model = mujoco.MjModel.from_xml_string(xml, model_assets)
    assert model.ngeom > 20
