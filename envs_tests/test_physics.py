"""IPE models, wall model, disk coverage and thrust curve against hand-computed values (the wake and the other
nuisance effects: test_realism.py)."""

import numpy as np
import pytest

from ipe_gym.config import build_config
from ipe_gym.physics import (
    CheesemanBennett,
    Exponential,
    ExponentialWall,
    MomentumCeiling,
    NoEffect,
    ProximityEffects,
    make_ipe_model,
)
from ipe_gym.physics.motors import ThrustCurve
from ipe_gym.physics.rays import RayLayout


def test_cheeseman_bennett_hand_values():
    model = CheesemanBennett(min_distance_ratio=0.5)
    # 1 / (1 - (1/4)^2) = 16/15; below the floor d/R = 0.5: 1 / (1 - 1/4) = 4/3
    np.testing.assert_allclose(model(np.array([1.0, 0.3, np.inf])), [16 / 15, 4 / 3, 1.0], rtol=1e-12)


def test_exponential_hand_values():
    model = Exponential(a=0.379, b=0.4)
    # exp(-0.48) = 0.6187834; exp(-3.2) = 0.0407622
    np.testing.assert_allclose(model(np.array([1.2, 8.0])), [1.2345189, 1.0154489], rtol=1e-6)


def test_momentum_ceiling_hand_values():
    model = MomentumCeiling(f_t=5.5)
    # 0.5 + 0.5 sqrt(1 + 5.5 / 11.52) = 0.5 + 0.5 * 1.2154963
    np.testing.assert_allclose(model(np.array([1.2])), [1.10774815], rtol=1e-6)


@pytest.mark.parametrize("model", [CheesemanBennett(), Exponential(), MomentumCeiling(), ExponentialWall()])
def test_models_monotone_bounded_and_fade(model):
    x = np.linspace(0.0, 40.0, 400)
    out = model(x)
    values = out[1] if isinstance(out, tuple) else out - 1.0  # wall: torque coefficient
    assert np.all(np.isfinite(values))
    assert np.all(np.diff(values) <= 1e-15), "effect must not grow with distance"
    assert values[0] < 1.0, "bounded near the surface"
    assert abs(values[-1]) < 1e-3, "fades far away"
    assert np.all(values >= 0)


def test_no_effect_and_wall_hand_values():
    np.testing.assert_array_equal(NoEffect()(np.array([0.1, 5.0])), [1.0, 1.0])
    force, torque = ExponentialWall(force_ratio=0.03, torque_ratio=0.287, decay=0.5)(np.array([2.0]))
    # exp(-1) = 0.36787944
    np.testing.assert_allclose([force[0], torque[0]], [0.011036383, 0.105581400], rtol=1e-7)


def test_model_selection_errors_name_the_key():
    section = {"model": "exponential", "exponential": {"a": 0.1, "c": 1.0}}
    with pytest.raises(ValueError, match=r"proximity\.ground\.exponential\.c"):
        make_ipe_model(section, "ground", 0.5)
    with pytest.raises(ValueError, match=r"proximity\.ground\.model"):
        make_ipe_model({"model": "magic"}, "ground", 0.5)


def _effects(proximity_override=None):
    cfg = build_config("ground")["proximity"]
    cfg.update(proximity_override or {})
    hubs = np.array(
        [[0.0575, -0.0575, 0.02], [-0.0575, -0.0575, 0.02], [-0.0575, 0.0575, 0.02], [0.0575, 0.0575, 0.02]]
    )
    layout = RayLayout(hubs, 0.0381, disk_rays=4, ring_fraction=0.7)
    return ProximityEffects(cfg, layout), layout


def _readings(layout, down=None, up=None, side=None):
    n_rot, s = layout.n_rotors, layout.samples_per_disk
    down = -np.ones((n_rot, s)) if down is None else down
    up = -np.ones((n_rot, s)) if up is None else up
    side = np.tile([-1.0, 0, 0, 0], (n_rot, 4, 1)) if side is None else side
    return np.concatenate([down.ravel(), up.ravel(), side.ravel()])[None]


def test_partial_disk_coverage_is_the_mean_over_rays():
    effects, layout = _effects()
    d = 0.05
    down = -np.ones((4, 5))
    down[0] = d  # rotor 1 fully over the surface
    down[1, [0, 1, 2]] = d  # rotor 2: hub and two ring rays
    out = effects.evaluate(_readings(layout, down=down), np.eye(3)[None], np.full((1, 4), 0.33))
    full = Exponential(a=0.379, b=0.4)(np.array([d / 0.0381]))[0]
    np.testing.assert_allclose(out.thrust_ratio[0], [full, (3 * full + 2) / 5, 1.0, 1.0], rtol=1e-12)
    assert out.d_ground[0] == pytest.approx(d)
    assert out.d_ceiling[0] == pytest.approx(effects.d_max)


def test_ground_and_ceiling_compose_multiplicatively():
    effects, layout = _effects()
    down, up = np.full((4, 5), 0.06), np.full((4, 5), 0.08)
    out = effects.evaluate(_readings(layout, down=down, up=up), np.eye(3)[None], np.full((1, 4), 0.33))
    g = effects.ground(np.array([0.06 / 0.0381]))[0]
    c = effects.ceiling(np.array([0.08 / 0.0381]))[0]
    np.testing.assert_allclose(out.thrust_ratio[0], g * c, rtol=1e-12)


def test_wall_force_points_at_the_wall_and_torque_tilts_toward_it():
    effects, layout = _effects()
    side = np.tile([-1.0, 0, 0, 0], (4, 4, 1))
    # the +x ray of the two front rotors hits a wall whose normal faces -x, 4 cm away
    side[[0, 3], 0] = [0.04, -1.0, 0.0, 0.0]
    thrust = np.full((1, 4), 0.33)
    out = effects.evaluate(_readings(layout, side=side), np.eye(3)[None], thrust)
    force_coef, torque_coef = ExponentialWall(force_ratio=0.03, torque_ratio=0.287, decay=0.5)(
        np.array([0.04 / 0.0381])
    )
    wrench = out.wall_wrench[0]
    np.testing.assert_allclose(wrench[[0, 3], 0], force_coef[0] * 0.33, rtol=1e-12)
    np.testing.assert_allclose(wrench[[1, 2]], 0.0)
    total = wrench.sum(axis=0)
    assert total[0] > 0 and abs(total[1]) < 1e-12 and abs(total[2]) < 1e-12
    # about +y (thrust tilts toward +x); includes the rotor-plane lever arm of the force
    expected_ty = 2 * (torque_coef[0] * 0.33 * 0.0381 + 0.02 * force_coef[0] * 0.33)
    assert total[4] == pytest.approx(expected_ty, rel=1e-9)
    assert out.d_wall[0] == pytest.approx(0.04)


def test_wall_distance_is_perpendicular_for_an_oblique_wall():
    effects, layout = _effects()
    side = np.tile([-1.0, 0, 0, 0], (4, 4, 1))
    n = -np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    side[0, 0] = [0.1, *n]  # +x ray, 10 cm along the ray to a wall at 45 degrees
    out = effects.evaluate(_readings(layout, side=side), np.eye(3)[None], np.full((1, 4), 0.33))
    assert out.d_wall[0] == pytest.approx(0.1 / np.sqrt(2))


def test_floor_hits_do_not_count_as_walls():
    effects, layout = _effects()
    side = np.tile([-1.0, 0, 0, 0], (4, 4, 1))
    side[0, 0] = [0.2, 0.0, 0.0, 1.0]  # a tilted vehicle's side ray reaching the floor
    out = effects.evaluate(_readings(layout, side=side), np.eye(3)[None], np.full((1, 4), 0.33))
    assert out.d_wall[0] == pytest.approx(effects.d_max)
    np.testing.assert_allclose(out.wall_wrench, 0.0)


def test_thrust_curve_round_trip():
    curve = ThrustCurve(max_thrust=0.85, exponent=2.0)
    u = np.linspace(0, 1, 11)
    np.testing.assert_allclose(curve.command(curve.thrust_fraction(u)), u, atol=1e-12)
    assert curve.thrust_fraction(np.array([0.5]))[0] == pytest.approx(0.25)
    assert curve.thrust_fraction(np.array([1.7]))[0] == 1.0


def test_rotation_helpers_agree_with_each_other_and_mujoco():
    import mujoco

    from ipe_gym.flight.rotations import qeuler, qexp, qmul, quat_from_euler

    euler = np.array([0.3, -0.2, 2.5])
    q = quat_from_euler(euler)
    np.testing.assert_allclose(qeuler(*q), euler, atol=1e-12)
    # qmul and qexp against MuJoCo's own quaternion functions
    expected, rotvec = np.empty(4), np.array([0.1, -0.4, 0.25])
    angle = np.linalg.norm(rotvec)
    mujoco.mju_axisAngle2Quat(expected, rotvec / angle, angle)
    np.testing.assert_allclose(qexp(*rotvec), expected, atol=1e-12)
    product = np.empty(4)
    mujoco.mju_mulQuat(product, q, expected)
    np.testing.assert_allclose(qmul(*q, *expected), product, atol=1e-12)
    # body x axis after the rotation, from MuJoCo, matches ZYX yaw and pitch
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, q)
    heading = mat.reshape(3, 3)[:, 0]
    assert np.arctan2(heading[1], heading[0]) == pytest.approx(euler[2])
    assert -np.arcsin(heading[2]) == pytest.approx(euler[1])
