"""The native step: documented MuJoCo interfaces only, engine errors as exceptions, a real escape
hatch, the tested MuJoCo version, and rays cast on the substeps the kernels read."""

import gc
import os
import subprocess
import sys
from importlib.metadata import requires

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from packaging.requirements import Requirement

import ipe_gym  # noqa: F401
from ipe_gym.sim import FlightSimulator

# An arena of 12 kB holds a free-flying cf134 but not the contacts of its landing: MuJoCo's stack
# allocator fails inside the control step. The old compiled loop called mj_step1/mj_step2 through
# ctypes, outside the bindings, so this reached MuJoCo's default handler, which ends the process.
SMALL_ARENA = """
import sys, types, mujoco, numpy as np, gymnasium as gym, ipe_gym, ipe_gym.vehicles as vehicle_module
class Spec:
    @staticmethod
    def from_file(path):
        spec = mujoco.MjSpec.from_file(path)
        spec.memory = 12000
        return spec
proxy = types.ModuleType("mujoco_with_a_small_arena")
proxy.__dict__.update({k: getattr(mujoco, k) for k in dir(mujoco) if not k.startswith("__")})
proxy.MjSpec = Spec
vehicle_module.mujoco = proxy  # where the vehicle MJCF is read
env = gym.make("IPEGround-v0", action_mode="motors", terminate_on_collision=False)
env.reset(seed=0)
print("native", env.unwrapped.simulator.native)
try:
    for _ in range(100):
        env.step(np.zeros(4, np.float32))
except mujoco.FatalError as error:
    print("FatalError", str(error).split(",")[0])
"""


def _python(code: str, cwd, **env) -> subprocess.CompletedProcess:
    # in a folder of its own: MuJoCo appends its warnings to MUJOCO_LOG.TXT in the working folder
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, "MUJOCO_GL": "egl", **env},
        timeout=300,
    )


@pytest.mark.parametrize("native", ["1", "0"])
def test_an_engine_error_in_the_loop_raises_fatal_error(native, tmp_path):
    run = _python(SMALL_ARENA, tmp_path, IPE_GYM_NATIVE=native)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"native {native == '1'}" in run.stdout
    assert "FatalError mj_stackAlloc: out of memory" in run.stdout


def test_the_escape_hatch_builds_nothing_native(tmp_path):
    code = (
        "import sys, numpy as np, gymnasium as gym, ipe_gym\n"
        "from ipe_gym import mujoco_native\n"
        "env = gym.make('IPECeiling-v0'); env.reset(seed=0); env.step(np.zeros(3, np.float32))\n"
        "print(env.unwrapped.simulator.native, 'ipe_gym.sim_callback' in sys.modules,\n"
        "      mujoco_native.register_symbols.cache_info().currsize, mujoco_native._library.cache_info().currsize)"
    )
    run = _python(code, tmp_path, IPE_GYM_NATIVE="0")
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["False", "False", "0", "0"]


def test_the_installed_mujoco_is_inside_the_tested_range():
    requirement = next(Requirement(r) for r in requires("ipe-gym") if Requirement(r).name == "mujoco")
    assert requirement.specifier, "mujoco must be pinned to the tested range"
    assert requirement.specifier.contains(mujoco.__version__), (mujoco.__version__, str(requirement.specifier))
    assert not requirement.specifier.contains("99.0"), "the range needs an upper bound"


def test_other_control_callbacks_are_put_back_and_other_models_left_alone():
    env = gym.make("IPECeiling-v0")
    env.reset(seed=0)
    assert env.unwrapped.simulator.native
    other = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    other_data = mujoco.MjData(other)
    calls = []
    mujoco.set_mjcb_control(lambda m, d: calls.append(1))
    try:
        motor = env.step(np.zeros(3, np.float32))[0]["motor"]
        assert calls == [] and np.all(motor > 0.5)  # ours ran in its place during the step
        assert mujoco.get_mjcb_control() is not None
        mujoco.mj_step(other, other_data, 3)
        assert len(calls) == 3  # the user's callback is back
    finally:
        mujoco.set_mjcb_control(None)
    # with ours never installed around it, a foreign model steps as plain MuJoCo
    fresh = mujoco.MjData(other)
    mujoco.mj_step(other, fresh, 3)
    np.testing.assert_array_equal(fresh.qpos, other_data.qpos)


def test_rays_are_cast_on_the_ray_ticks_through_a_300_s_episode():
    """MuJoCo's sensor interval, not the kernels, decides when rays are cast: over 150,000 substeps
    (IPECeilingSim-v0's episode) a reading changes exactly on the substeps the kernels read."""
    sim = FlightSimulator(gym.make("IPECeiling-v0").unwrapped.config)
    model, data = sim.model, mujoco.MjData(sim.model)
    model.opt.gravity[:] = 0.0
    data.qpos[:3], data.qpos[3], data.qvel[2] = (0.0, 0.0, 1.0), 1.0, 1e-4  # drifting slowly upward
    ray = sim.scene.ray_sensor_offset
    ticks = sim.params.ray_ticks.astype(bool)
    previous, wrong = None, []
    for k in range(150_000):
        mujoco.mj_step1(model, data)
        reading = data.sensordata[ray]
        if previous is not None and (reading != previous) != ticks[k % sim.substeps]:
            wrong.append(k)
        previous = reading
        mujoco.mj_step2(model, data)
    assert wrong == []
    assert ticks.sum() == 5 and not ticks[0]


def test_stepping_a_vehicles_data_outside_a_control_step_leaves_the_flight_stack_alone():
    env = gym.make("IPECeiling-v0")
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))  # our callback is installed from here on
    sim = env.unwrapped.simulator
    state = [a.copy() for a in sim.state]
    data = sim.datas[0]
    mujoco.mj_forward(sim.model, data)
    mujoco.mj_step(sim.model, data, 2)
    for before, after in zip(state, sim.state):
        np.testing.assert_array_equal(before, after)
    model = sim.model
    env.close()
    del env, sim
    gc.collect()
    assert data.userdata[0] == 0.0  # unmarked once its simulator is gone: the callback ignores it
    mujoco.mj_step(model, data, 2)


def test_mujoco_profiling_timer_is_off_during_a_step_and_put_back_after():
    """The env's data record no stage times (the timer was off; MuJoCo still counts the stages), a
    user's timer is the one in place after the step, and other data keep timing with it; the
    rollout is the same either way."""
    env = gym.make("IPECeiling-v0")
    env.reset(seed=3)
    data = env.unwrapped.simulator.datas[0]
    step_time = data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration
    other = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    other_data = mujoco.MjData(other)
    ticks = []

    def user_timer():
        ticks.append(1)
        return float(len(ticks))

    mujoco.set_mjcb_time(user_timer)
    try:
        for _ in range(3):
            observation = env.step(np.zeros(3, np.float32))[0]
        assert ticks == []  # MuJoCo never read the clock inside the env's step
        assert data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration == step_time
        assert mujoco.get_mjcb_time() is user_timer
        mujoco.mj_step(other, other_data)
        assert ticks and other_data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0
    finally:
        mujoco.set_mjcb_time(None)
    timed = _python(
        "import numpy as np, gymnasium as gym, mujoco, ipe_gym\n"
        "env = gym.make('IPECeiling-v0'); env.reset(seed=3)\n"
        "timer = env.unwrapped.simulator.datas[0].timer[mujoco.mjtTimer.mjTIMER_STEP]\n"
        "before = timer.duration\n"
        "for _ in range(3): obs = env.step(np.zeros(3, np.float32))[0]\n"
        "print(timer.duration > before)\n"
        "print(obs['motor'].tobytes().hex())",
        None,
        IPE_GYM_MUJOCO_TIMERS="1",
    )
    assert timed.returncode == 0, timed.stderr
    timed_steps, motor = timed.stdout.split()
    assert timed_steps == "True"  # kept on when asked
    assert motor == observation["motor"].tobytes().hex()  # timing changes no number


def test_nested_profiling_timer_pauses_restore_what_the_first_found():
    from ipe_gym.mujoco_native import ProfilingTimerPause

    pause = ProfilingTimerPause()
    slot = pause.slot()
    assert slot is not None
    before = slot.value
    assert before is not None  # the bindings' default timer, installed with the first MjData
    pause.pause()
    pause.pause()
    assert slot.value is None
    pause.resume()
    assert slot.value is None  # the outer pause still holds
    pause.resume()
    assert slot.value == before
    pause.resume()  # one resume too many changes nothing
    assert slot.value == before
    pause.pause()
    assert slot.value is None
    pause.resume()
    assert slot.value == before
