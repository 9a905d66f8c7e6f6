"""A user's observation channel, added from outside the package with one class and one
registration call (examples/extend_channel.py), is observed, bounded and configurable."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env


@pytest.fixture(scope="module")
def example(run_example):
    return run_example("extend_channel.py")


def test_voltage_matches_momentum_theory_and_sags_less_in_ground_effect(example):
    traces = {z: v for z, (v, _) in example["hover_voltages"](heights=(0.06, 0.5), steps=40).items()}
    charges = {z: c for z, (_, c) in example["hover_voltages"](heights=(0.06, 0.5), steps=40).items()}
    # free air: hover thrust m g / 4 per rotor, ideal power T^1.5 / sqrt(2 rho pi R^2) / efficiency
    mass, radius = 0.134, 0.0381  # cf134.xml
    thrust = mass * 9.81 / 4
    power = 4 * thrust**1.5 / np.sqrt(2 * 1.225 * np.pi * radius**2) / 0.5
    expected = 8.4 - power / 8.4 * 0.08
    assert traces[0.5][1] == pytest.approx(expected, abs=0.003)
    # the pack drains by I t / capacity: 40 steps of 50 ms at the hover current
    assert np.all(np.diff(charges[0.5]) < 0)
    assert 1 - charges[0.5][-1] == pytest.approx(power / 8.4 * 2.0 / (3.6 * 1100), rel=0.05)
    assert traces[0.06][5:].mean() > traces[0.5][5:].mean() + 0.01  # less rotor power near the ground


def test_the_channel_is_part_of_a_valid_env_and_its_config_is_checked(example):
    env = gym.make("IPEGround-v0", config=example["CONFIG"])
    assert "battery_voltage" in env.observation_space.spaces
    assert env.observation_space["battery_voltage"].shape == (1,)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    bad = {"observations": {"channels": ["motor", "battery_voltage"], "battery_voltage": {"cells": -2}}}
    with pytest.raises(ValueError, match=r"observations\.battery_voltage\.cells"):
        gym.make("IPEGround-v0", config=bad)
    with pytest.raises(ValueError, match=r"observations\.channels\[1\]"):
        gym.make("IPEGround-v0", config={"observations": {"channels": ["motor", "battery_volts"]}})


def test_the_vector_env_observes_it_for_every_vehicle(example):
    vec = gym.make_vec("IPEGround-v0", num_envs=3, vectorization_mode="vector_entry_point", config=example["CONFIG"])
    obs, _ = vec.reset(seed=0)
    assert obs["battery_voltage"].shape == (3, 1)
    obs, *_ = vec.step(np.zeros((3, 3), dtype=np.float32))
    assert np.all(obs["battery_voltage"] > 8.0)
    vec.close()
