"""The generated MJCF: named elements, committed files up to date, assets in the package."""

import math

import mujoco
import numpy as np
import pytest

from mjdrive import assets, scene
from mjdrive.centerline import load_track


@pytest.mark.parametrize("name", ["paper", "oval"])
def test_committed_track_mjcf_is_regenerated_identically(name):
    committed = assets.track_xml(name).read_text()
    assert scene.track_mjcf(load_track(name)) == committed, (
        f"models/tracks/{name}.xml is stale: run `mjdrive-make-track {name}`"
    )


def _walls(model) -> dict[str, int]:
    names = [model.geom(i).name for i in range(model.ngeom)]
    return {side: sum(n.startswith(f"wall_{side}_") for n in names) for side in ("left", "right")}


CAR_AND_FLOOR = [
    "floor",
    "chassis",
    "ballast",
    "skid_front",
    "skid_rear",
    "mast",
    "wheel_left",
    "wheel_left_visual",
    "wheel_right",
    "wheel_right_visual",
]


def test_model_has_named_elements():
    # a missing name raises KeyError: each lookup below also checks the element exists
    xml, model_assets = scene.get_model_and_assets("paper")
    model = mujoco.MjModel.from_xml_string(xml, model_assets)
    car = model.body("car").id
    assert car > 0 and model.body_parentid[car] == 0  # a body of its own, under the world
    root = model.joint("car_root").id
    assert model.jnt_type[root] == mujoco.mjtJoint.mjJNT_FREE and model.jnt_bodyid[root] == car
    for i in range(8):  # rangefinder i reads along site i, which rides on the car
        sensor, site = model.sensor(f"range_{i}").id, model.site(f"range_{i}").id
        assert model.sensor_type[sensor] == mujoco.mjtSensor.mjSENS_RANGEFINDER
        assert model.sensor_objtype[sensor] == mujoco.mjtObj.mjOBJ_SITE
        assert model.sensor_objid[sensor] == site and model.site_bodyid[site] == car
    cameras = [model.camera(name).id for name in ("top", "chase")]
    assert list(model.cam_bodyid[cameras]) == [0, car]  # top: fixed above; chase: on the car
    chassis = model.geom("chassis").id
    for name in ("wall_left_0", "wall_right_0"):  # static boxes the car collides with
        wall = model.geom(name).id
        assert model.geom_type[wall] == mujoco.mjtGeom.mjGEOM_BOX and model.geom_bodyid[wall] == 0
        assert model.geom_contype[wall] & model.geom_conaffinity[chassis]
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # a start pose every 500 m of the 7 km track: "start" at 0 m, then s00500 ... s07000
    keys = [model.key(i).name for i in range(model.nkey)]
    assert keys == ["start"] + [f"s{500 * k:05d}" for k in range(1, 15)]
    assert math.ceil(load_track("paper").length / 500.0) == 15
    # Straight runs are merged into single boxes: far fewer walls than centerline vertices x2.
    walls = _walls(model)
    assert 0 < walls["left"] + walls["right"] < 2 * len(load_track("paper").centerline)
    not_walls = [model.geom(i).name for i in range(model.ngeom)]
    assert [n for n in not_walls if not n.startswith("wall_")] == CAR_AND_FLOOR


def test_generated_model_for_a_user_track_loads():
    theta = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    from mjdrive.centerline import Track

    track = Track.from_points(np.stack([25 * np.cos(theta), 15 * np.sin(theta)], 1), 4.0)
    xml, model_assets = scene.get_model_and_assets(track)
    model = mujoco.MjModel.from_xml_string(xml, model_assets)
    # no straight runs on an ellipse: one wall box per centerline segment on each side
    assert _walls(model) == {"left": 48, "right": 48}
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert [n for n in names if not n.startswith("wall_")] == CAR_AND_FLOOR
    assert model.ngeom == 2 * 48 + len(CAR_AND_FLOOR)
    assert model.key("start").id == 0 and model.nkey == math.ceil(track.length / 500.0)
