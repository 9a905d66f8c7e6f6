"""Nuisance effects are components: the wake is the built-in one, and a user's effect, one class plus
one registration call, runs in the compiled loop with its own state, parameters and draws."""

import gymnasium as gym
import numpy as np
import pytest

from ipe_gym.components import REGISTRY, Positive, register
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig


class ThrustLoss(Nuisance):
    """Every rotor gives ``factor`` of its thrust (a worn propeller), with a per-substep random
    flutter of relative size ``flutter`` (standard normals from the env's stream)."""

    name = "thrust_loss"

    class Config(NuisanceConfig):
        factor: Positive = 0.9
        flutter: float = 0.0

    def state_size(self):
        return 1  # counts the substeps it ran

    def noise_per_substep(self):
        return self.rotors

    def params(self):
        return np.array([self.config.factor, self.config.flutter * self.noise_scale])

    @staticmethod
    def kernel(rotors, state, p, noise, inputs, outputs):
        state[0] += 1.0
        for r in range(rotors):  # outputs[:rotors]: the thrust factors
            outputs[r] = outputs[r] * (p[0] + p[1] * noise[r])


@pytest.fixture
def thrust_loss():
    register(ThrustLoss)
    yield
    REGISTRY.unregister("nuisance", "thrust_loss")


def _hover(config, steps=30):
    env = gym.make("IPEGround-v0", config=config)
    obs, _ = env.reset(seed=0, options={"position": (0.0, 0.0, 0.6)})
    for _ in range(steps):
        obs, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
    sim = env.unwrapped.simulator
    env.close()
    return obs, info, sim


def test_the_wake_is_the_first_built_in_effect_and_ideal_flies_it_alone():
    assert REGISTRY.names("nuisance")[:6] == ("wake", "battery", "motor_variation", "payload", "air", "imu_vibration")
    _, _, sim = _hover({"realism": "ideal"}, steps=1)
    assert [e.name for e in sim.nuisances] == ["wake"]
    assert sim.state.nuisance_state.shape == (1, 8)  # two unit-variance stages per rotor


def test_a_users_effect_is_off_until_enabled_then_changes_the_flight(thrust_loss):
    base, _, sim = _hover({"noise_scale": 0.0, "realism": "ideal"})
    assert [e.name for e in sim.nuisances] == ["wake"]  # registered, not enabled
    lossy, info, sim = _hover(
        {"noise_scale": 0.0, "realism": "ideal", "nuisance": {"thrust_loss": {"enabled": True, "factor": 0.81}}}
    )
    assert [e.name for e in sim.nuisances] == ["wake", "thrust_loss"]
    # the position loop restores the weight: T = T_max u^2 * 0.81, so u grows by 1 / 0.9
    assert lossy["motor"].mean() / base["motor"].mean() == pytest.approx(1 / 0.9, rel=0.01)
    starts = sim.params.nuisance_state_start
    assert sim.state.nuisance_state[0, starts[1]] == 30 * sim.substeps  # it ran every substep


def test_its_draws_come_from_the_seed_and_its_config_is_validated(thrust_loss):
    config = {"nuisance": {"thrust_loss": {"enabled": True, "flutter": 0.02}}}
    a, _, _ = _hover(config, steps=10)
    b, _, _ = _hover(config, steps=10)
    c, _, _ = _hover({**config, "noise_scale": 0.0}, steps=10)
    np.testing.assert_array_equal(a["motor"], b["motor"])
    assert not np.array_equal(a["motor"], c["motor"])
    with pytest.raises(ValueError, match=r"nuisance\.thrust_loss\.factor"):
        gym.make("IPEGround-v0", config={"nuisance": {"thrust_loss": {"enabled": True, "factor": -1.0}}})


def test_a_config_without_defaults_is_refused_at_registration():
    class Unset(Nuisance):
        name = "unset_gain"

        class Config(NuisanceConfig):
            gain: Positive  # no default: it could not be a config default

        @staticmethod
        def kernel(rotors, state, p, noise, intensity, gain):
            pass

    with pytest.raises(ValueError, match="nuisance 'unset_gain'.*needs a default.*gain"):
        register(Unset)
    assert "unset_gain" not in REGISTRY.names("nuisance")
