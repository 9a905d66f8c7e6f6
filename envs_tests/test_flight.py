"""Closed-loop flight: hover, tracking, collisions, arena, estimator."""

import gymnasium as gym
import numpy as np
import pytest


@pytest.mark.parametrize("env_id", ["IPECeiling-v0", "IPECeilingSim-v0"])
def test_thirty_second_hover_holds_within_a_centimetre(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=4)
    start, errors, att_err = info["position"].copy(), [], []
    for _ in range(600):
        obs, _, terminated, _, info = env.step(np.zeros(3, np.float32))
        assert not terminated
        errors.append(np.linalg.norm(info["position"] - start))
        att_err.append(np.abs(obs["att_err"]).max())
    assert max(errors) < 0.01, f"max hover error {max(errors):.4f} m"
    assert 0 < max(att_err) < 0.02  # the EKF follows the motion capture closely, but not exactly


@pytest.mark.parametrize("env_id, start", [("IPEWall-v0", (-0.6, 0.0, 1.0)), ("IPECeilingSim-v0", (0.0, 0.0, 1.0))])
def test_tracks_a_slow_sinusoid(env_id, start):
    env = gym.make(env_id)
    _, info = env.reset(seed=0, options={"position": start})
    start, dt, max_speed = info["position"].copy(), env.unwrapped.simulator.control_dt, env.unwrapped.max_speed
    # 20 s period, 6.3 cm/s peak: slow, like the paper's training flights
    amplitude, omega, errors = 0.2, 2 * np.pi / 20.0, []
    for k in range(400):
        dx = amplitude * (np.sin(omega * (k + 1) * dt) - np.sin(omega * k * dt))
        _, _, terminated, _, info = env.step(np.array([dx / dt / max_speed, 0, 0], np.float32))
        assert not terminated
        target = start[0] + amplitude * np.sin(omega * (k + 1) * dt)
        errors.append(abs(info["position"][0] - target))
    # the first 5 s hold the start transient (the setpoint starts at its peak velocity)
    assert max(errors[100:]) < 0.015, f"max tracking error {max(errors[100:]):.4f} m"


def test_collision_is_detected_and_terminates():
    env = gym.make("IPEWall-v0")
    env.reset(seed=0, options={"position": (0.3, 0.0, 1.0)})
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([1.0, 0, 0], np.float32))
        if terminated:
            break
    assert terminated and info["collision"] and not info["out_of_arena"]
    assert info["position"][0] > 0.4


def test_collision_without_termination_when_disabled():
    env = gym.make("IPEGround-v0", action_mode="motors", terminate_on_collision=False)
    env.reset(seed=0, options={"position": (0.0, 0.0, 0.1)})
    collided = False
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.zeros(4, np.float32))
        assert not terminated
        collided |= info["collision"]
    assert collided and info["position"][2] < 0.05


def test_leaving_the_arena_terminates():
    env = gym.make("IPEGround-v0", action_mode="motors")
    env.reset(seed=0, options={"position": (0.0, 0.0, 1.5)})
    for _ in range(60):
        _, _, terminated, _, info = env.step(np.ones(4, np.float32))
        if terminated:
            break
    assert terminated and info["out_of_arena"] and not info["collision"]


def test_approaching_the_ceiling_lowers_the_command():
    env = gym.make("IPECeiling-v0", config={"noise_scale": 0.0}, action_mode="position")
    commands = []
    for z in (1.0, 1.43):
        env.reset(seed=0, options={"position": (0.0, 0.0, z)})
        for _ in range(60):
            obs, *_ = env.step(np.array([0, 0, z], np.float32))
        commands.append(obs["motor"].mean())
    assert commands[1] < 0.97 * commands[0]


@pytest.mark.parametrize("ratio", [1.2, 6.3])
def test_simulation_study_band_is_reachable(ratio):
    """IPECeilingSim-v0 holds d_c/R at both ends of the paper's band [1.2, 6.3]."""
    env = gym.make("IPECeilingSim-v0", action_mode="position")
    radius = env.unwrapped.rotor_radius
    z = 2.0 - 0.05 - ratio * radius  # ceiling at 2.0 m, rotor plane 5 cm above the centre of mass
    env.reset(seed=0, options={"position": (0.0, 0.0, z)})
    distances = []
    for _ in range(200):
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0, z], np.float32))
        assert not terminated
        distances.append(info["d_ceiling"] / radius)
    assert np.mean(distances[100:]) == pytest.approx(ratio, abs=0.1)
