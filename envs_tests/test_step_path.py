"""The compiled pieces of a control step against the NumPy formulas they replaced (issue 16: the
env's Python side), and the simulator's readout against what MuJoCo holds."""

import gymnasium as gym
import numpy as np
import pytest

import ipe_gym  # noqa: F401
from ipe_gym.envs import interface
from ipe_gym.envs.goal_task import REWARD_TERMS, GoalTask, GoalTaskSpec
from ipe_gym.flight.estimator import ekf_predict, ekf_update
from ipe_gym.flight.rotations import qexp, qmul


class _ReferenceTask:
    """The goal task as it was written in NumPy before it was compiled (one vehicle at a time)."""

    def __init__(self, spec, n):
        self.spec, self.goals = spec, np.repeat(spec.goals[None], n, axis=0)
        self.goal_index, self.reference, self.succeeded = np.zeros(n, int), np.zeros(n), np.zeros(n, bool)

    def _advance(self, i, position):
        switched = False
        while (
            self.goal_index[i] < self.goals.shape[1] - 1
            and np.hypot(*(self.goals[i, self.goal_index[i], :2] - position[:2])) < self.spec.switch_radius
        ):
            self.goal_index[i] += 1
            switched = True
        return switched

    def reset(self, i, position):
        self.goal_index[i], self.succeeded[i] = 0, False
        self._advance(i, position)
        self.reference[i] = np.linalg.norm(self.goals[i, self.goal_index[i]] - position)

    def step(self, position, collision, active, out_of_arena):
        n, w = len(self.goal_index), self.spec.weights
        terms, success = {name: np.zeros(n) for name in REWARD_TERMS}, np.zeros(n, bool)
        for i in np.flatnonzero(active):
            distance = np.linalg.norm(self.goals[i, self.goal_index[i]] - position[i])
            terms["progress"][i] = w["progress"] * (self.reference[i] - distance)
            if self._advance(i, position[i]):
                distance = np.linalg.norm(self.goals[i, self.goal_index[i]] - position[i])
            self.reference[i] = distance
            last = self.goal_index[i] == self.goals.shape[1] - 1
            success[i] = last and distance < self.spec.goal_radius and not self.succeeded[i]
            self.succeeded[i] |= success[i]
            terms["collision"][i] = w["collision"] * float(collision[i])
            terms["success"][i] = w["success"] * float(success[i])
            terms["time"][i] = w["time"]
            terms["out_of_arena"][i] = w["out_of_arena"] * float(out_of_arena[i])
        return sum((terms[name] for name in REWARD_TERMS), np.zeros(n)), terms, success


def test_compiled_goal_task_equals_the_numpy_one():
    goals = np.array([[0.3, 0.0, 1.0], [0.6, 0.2, 1.1], [0.6, 0.5, 1.0]])
    weights = {"progress": 10.0, "collision": -10.0, "success": 10.0, "time": -0.01, "out_of_arena": -5.0}
    spec = GoalTaskSpec(goals, switch_radius=0.05, goal_radius=0.06, weights=weights)
    n, rng = 6, np.random.default_rng(3)
    task, reference = GoalTask(spec, n), _ReferenceTask(spec, n)
    position = np.tile([0.0, 0.0, 1.0], (n, 1))
    for i in range(n):
        task.reset(i, position[i])
        reference.reset(i, position[i])
    switches = successes = 0
    for _ in range(400):
        # drift toward the active goals with noise, so vehicles pass goals, succeed and wander off
        position += 0.1 * (task.active_goal() - position) + rng.normal(0.0, 0.01, (n, 3))
        collision, active, outside = rng.random(n) < 0.1, rng.random(n) < 0.8, rng.random(n) < 0.05
        before = task.goal_index.copy()
        reward, success, infos = task.step(position, collision, active=active, out_of_arena=outside)
        expected_reward, expected_terms, expected_success = reference.step(position, collision, active, outside)
        np.testing.assert_allclose(reward, expected_reward, rtol=1e-12, atol=1e-15)
        for name in REWARD_TERMS:
            np.testing.assert_allclose(infos[f"reward_{name}"], expected_terms[name], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(success, expected_success)
        np.testing.assert_array_equal(infos["is_success"], expected_success)
        np.testing.assert_array_equal(task.goal_index, reference.goal_index)
        np.testing.assert_array_equal(infos["goal_index"], reference.goal_index)
        # the step's goal and distance are bitwise those the task reports between steps
        np.testing.assert_array_equal(infos["goal"], task.active_goal())
        np.testing.assert_array_equal(infos["goal_distance"], task.goal_distance(position))
        np.testing.assert_allclose(task.goal_distance(position), np.linalg.norm(task.active_goal() - position, axis=1))
        switches += int((task.goal_index != before).sum())
        successes += int(success.sum())
    assert switches > n and successes > 0  # the comparison covered goal switches and successes


def _numpy_ekf_predict(quat, bias, cov, gyro, dt, process):
    w = (gyro - bias) * dt
    q = np.array(qmul(*quat, *qexp(*w)))
    f = np.eye(6)
    f[0, 1], f[0, 2], f[1, 0], f[1, 2], f[2, 0], f[2, 1] = w[2], -w[1], -w[2], w[0], w[1], -w[0]
    f[:3, 3:] = -dt * np.eye(3)
    return q / np.linalg.norm(q), f @ cov @ f.T + np.diag(process)


def _numpy_ekf_update(quat, bias, cov, measured, variance):
    d = qmul(quat[0], -quat[1], -quat[2], -quat[3], *measured)
    residual = 2.0 * np.sign(d[0] if d[0] != 0 else 1.0) * np.array(d[1:])
    gain = cov[:, :3] @ np.linalg.inv(cov[:3, :3] + variance * np.eye(3))
    correction = gain @ residual
    q = np.array(qmul(*quat, *qexp(*correction[:3])))
    new = cov - gain @ cov[:3, :]
    return q / np.linalg.norm(q), bias + correction[3:], 0.5 * (new + new.T)


def test_ekf_written_out_equals_its_matrix_form():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.normal(size=(6, 6))
        cov = a @ a.T * 1e-3 + 1e-4 * np.eye(6)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        bias, gyro, process = rng.normal(0, 0.01, 3), rng.normal(0, 0.5, 3), rng.uniform(1e-8, 1e-6, 6)
        measured = quat + rng.normal(0, 0.01, 4)
        measured /= np.linalg.norm(measured)
        expected_quat, expected_cov = _numpy_ekf_predict(quat, bias, cov, gyro, 0.01, process)
        q, b, c = quat.copy(), bias.copy(), cov.copy()
        ekf_predict(q, b, c, gyro, 0.01, process)
        np.testing.assert_allclose(q, expected_quat, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c, expected_cov, rtol=1e-10, atol=1e-16)
        expected_quat, expected_bias, expected_cov = _numpy_ekf_update(q, b, c, measured, 4e-6)
        ekf_update(q, b, c, measured, 4e-6)
        np.testing.assert_allclose(q, expected_quat, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(b, expected_bias, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(c, expected_cov, rtol=1e-8, atol=1e-15)


def test_velocity_actions_move_the_setpoint_as_the_numpy_formula_did():
    env = gym.make("IPEGround-v0").unwrapped
    sim, rng = env.simulator, np.random.default_rng(1)
    low, high, dt = env.arena_low, env.arena_high, sim.control_dt
    for _ in range(200):
        sim.position_sp[:] = rng.uniform(low - 0.01, high + 0.01, (1, 3))
        actions = rng.uniform(-1.5, 1.5, (1, 3))
        before = sim.position_sp.copy()
        target = np.minimum(np.maximum(before + np.clip(actions, -1, 1) * env.max_speed * dt, low), high)
        interface.apply_actions(sim, "velocity", actions, env.max_speed, low, high)
        np.testing.assert_array_equal(sim.position_sp, target)
        np.testing.assert_array_equal(sim.velocity_sp, (target - before) / dt)


@pytest.mark.parametrize("env_id", ["IPEGround-v0", "IPECourse-v0"])
def test_info_is_what_mujoco_holds_after_steps_and_autoresets(env_id):
    vec = gym.make_vec(
        env_id, num_envs=3, vectorization_mode="vector_entry_point", max_episode_steps=30, action_mode="motors"
    )
    vec.reset(seed=5, options={"position": (0.0, 0.0, 1.5)})
    sim, rng, resets, departures = vec.unwrapped.simulator, np.random.default_rng(2), 0, 0
    low, high = sim.arena
    for _ in range(60):
        # full thrust takes vehicle 0 out through the top of the arena; the others fly at random
        actions = np.vstack([np.ones(4), rng.uniform(0.4, 0.8, (2, 4))]).astype(np.float32)
        _, _, terminated, truncated, info = vec.step(actions)
        resets += int((terminated | truncated).sum())
        departures += int(info["out_of_arena"].sum())
        for i in range(3):
            truth = sim.true_state(i)
            np.testing.assert_array_equal(info["position"][i], truth["position"])
            np.testing.assert_array_equal(info["velocity"][i], truth["velocity"])
            np.testing.assert_allclose(info["attitude"][i], truth["attitude"], atol=1e-15)
            assert info["out_of_arena"][i] == bool(np.any((truth["position"] < low) | (truth["position"] > high)))
    assert resets > 0 and departures > 0  # rows after autoresets and departures were among those checked


def test_a_non_finite_state_is_reported():
    env = gym.make("IPEGround-v0").unwrapped
    env.reset(seed=0)
    sim = env.simulator
    sim.datas[0].qpos[4] = np.nan
    sim.true_states()  # refreshes the readout, as a step does
    with pytest.raises(RuntimeError, match="became unstable"):
        sim._check_finite()


def test_trim_acceleration_is_the_position_loop_solved_backwards():
    """At rest on its setpoint with the trim as its integral, the position loop asks for exactly the
    tilt that holds a sideways push and the commanded thrust it was solved for, at any yaw."""
    from ipe_gym.flight.control import PositionController, tilt_against, trim_acceleration

    mass, total = 0.134, 1.27
    for force, yaw in (((0.02, 0.0, 0.0), 0.0), ((-0.01, 0.015, 0.003), 1.1), ((0.0, 0.0, 0.0), -2.0)):
        roll, pitch = tilt_against(np.array(force), mass, yaw)
        gains = {"rate_hz": 20, "kp": [10.0, 10.0, 20.0], "kd": [5.0, 5.0, 7.0], "ki": [5.0, 5.0, 15.0]}
        ctrl = PositionController({**gains, "integral_limit": 3.0, "max_tilt": 0.35}, mass, 4 * 0.85, 1)
        ctrl.reset(0, trim_acceleration(total, mass, np.array([roll, pitch, yaw]), np.array([roll, pitch, yaw])))
        attitude_sp, thrust_sp = np.zeros((1, 3)), np.zeros(1)
        here, still = np.zeros((1, 3)), np.zeros((1, 3))
        ctrl(here, still, here, still, np.array([[roll, pitch, yaw]]), np.array([yaw]), attitude_sp, thrust_sp)
        np.testing.assert_allclose(attitude_sp[0], (roll, pitch, yaw), atol=1e-12)
        assert thrust_sp[0] == pytest.approx(total, rel=1e-12)
        # the tilt points the thrust along m g z - force
        c, s = np.cos(yaw), np.sin(yaw)
        forward = np.sin(pitch) * np.cos(roll)
        left = -np.sin(roll)
        up = np.cos(pitch) * np.cos(roll)
        along = np.array([c * forward - s * left, s * forward + c * left, up])
        wanted = np.array([-force[0], -force[1], mass * 9.81 - force[2]])
        np.testing.assert_allclose(along, wanted / np.linalg.norm(wanted), atol=1e-9)
