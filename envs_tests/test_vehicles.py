"""Vehicles are components: shipped ones are a YAML of overrides over assets/vehicles/base.yaml,
a user's is one class plus one registration call."""

import gymnasium as gym
import numpy as np
import pytest

from ipe_gym.components import REGISTRY, register
from ipe_gym.config import build_config
from ipe_gym.vehicles import Vehicle, base_config, vehicle


def test_shipped_vehicles_state_only_what_differs_from_the_base():
    assert set(REGISTRY.names("vehicle")) >= {"cf134", "quad1250"}
    assert vehicle("cf134").overrides() == {"realism": "physical"}  # the base is its own; it flies its preset
    assert set(vehicle("cf134").presets()) == {"physical"}
    overrides = vehicle("quad1250").overrides()
    assert overrides["motor"]["max_thrust"] == 6.5
    assert "estimator" not in overrides  # inherited whole
    cfg = build_config("ceiling_sim")
    assert cfg["vehicle"] == "quad1250" and cfg["motor"]["max_thrust"] == 6.5
    assert cfg["estimator"] == base_config()["estimator"]
    assert cfg["proximity"]["ceiling"]["model"] == "cheeseman_bennett"


class _Heavier(Vehicle):
    name, mjcf = "cf134_strong_motors", vehicle("cf134").mjcf

    @classmethod
    def overrides(cls):
        return {"motor": {"max_thrust": 1.2}}


class _Typo(Vehicle):
    name, mjcf = "cf134_typo", vehicle("cf134").mjcf

    @classmethod
    def overrides(cls):
        return {"motor": {"max_thrustt": 1.2}}


@pytest.fixture
def user_vehicles():
    register(_Heavier)
    register(_Typo)
    yield
    REGISTRY.unregister("vehicle", _Heavier.name)
    REGISTRY.unregister("vehicle", _Typo.name)


def test_a_user_vehicle_flies_with_its_own_parameters(user_vehicles):
    commands = {}
    for name in ("cf134", _Heavier.name):
        env = gym.make("IPEGround-v0", config={"vehicle": name})
        obs, _ = env.reset(seed=0, options={"position": (0.0, 0.0, 0.6)})
        for _ in range(5):
            obs, *_ = env.step(np.zeros(3, dtype=np.float32))
        commands[name] = float(obs["motor"].mean())
        env.close()
    # hover u = sqrt(m g / (4 T_max)) for the quadratic thrust curve, so u scales as T_max^-1/2
    assert commands[_Heavier.name] / commands["cf134"] == pytest.approx(np.sqrt(0.85 / 1.2), rel=0.01)


def test_a_vehicle_override_with_an_unknown_key_names_it(user_vehicles):
    with pytest.raises(ValueError, match=r"vehicle 'cf134_typo'.*unknown config key 'motor\.max_thrustt'"):
        build_config("ground", {"vehicle": _Typo.name})


def test_registering_a_vehicle_without_its_mjcf_is_refused(tmp_path):
    class Missing(Vehicle):
        name, mjcf = "nowhere", tmp_path / "nowhere.xml"

    with pytest.raises(ValueError, match="nowhere.xml does not exist"):
        register(Missing)
    assert "nowhere" not in REGISTRY.names("vehicle")
