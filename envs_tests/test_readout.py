"""The compiled readout (ipe_gym.envs.readout): each operation against NumPy, its layout, its checks,
and a user's channel that declares a compiled read."""

import gymnasium as gym
import numpy as np
import pytest

from ipe_gym.components import REGISTRY, register
from ipe_gym.envs.channels import Channel
from ipe_gym.envs.readout import (
    CLIP,
    COPY,
    GOAL_DIFFERENCE,
    SIDE_MEANS,
    WRAPPED_DIFFERENCE,
    CompiledRead,
    ObservationReadout,
    side_means,
)


def test_every_operation_matches_numpy_in_a_channel_major_block():
    rng = np.random.default_rng(0)
    n = 3
    a, b = rng.normal(0, 4, (n, 3)), rng.normal(0, 4, (n, 3))
    command = rng.uniform(0, 1, (n, 4))
    members = np.array([[0, 1], [2, 3], [0, -1], [1, 2]], dtype=np.int64)
    goals = rng.normal(0, 3, (n, 2, 3))
    goal_index = np.array([0, 1, 1], dtype=np.int64)
    reads = [
        ("copy", 3, CompiledRead(COPY, (a,))),
        ("clip", 3, CompiledRead(CLIP, (a,), 2.0)),
        ("wrapped", 3, CompiledRead(WRAPPED_DIFFERENCE, (a, b))),
        ("sides", 4, CompiledRead(SIDE_MEANS, (command,), table=members)),
        ("goal", 3, CompiledRead(GOAL_DIFFERENCE, (goals.reshape(n, -1), b), 1.5, table=goal_index)),
    ]
    readout = ObservationReadout(reads, n)
    assert readout.width == 16
    out = np.empty(n * readout.width, np.float32)
    readout.run(out)
    block = {name: out[readout.slices[name]].reshape(n, k) for name, k, _ in reads}
    expected = {
        "copy": a,
        "clip": np.clip(a, -2, 2),
        "wrapped": (a - b + np.pi) % (2 * np.pi) - np.pi,
        "sides": np.stack(
            [command[:, [0, 1]].mean(1), command[:, [2, 3]].mean(1), command[:, 0], command[:, [1, 2]].mean(1)], 1
        ),
        "goal": np.clip(goals[np.arange(n), goal_index] - b, -1.5, 1.5),
    }
    for name, value in expected.items():
        np.testing.assert_allclose(block[name], value.astype(np.float32), rtol=1e-6, err_msg=name)
    # the sources and the goal index are read live, as their owners update them in place
    a += 1.0
    goal_index[0] = 1
    readout.run(out)
    np.testing.assert_allclose(out[readout.slices["copy"]].reshape(n, 3), a.astype(np.float32), rtol=1e-6)
    np.testing.assert_allclose(
        out[readout.slices["goal"]].reshape(n, 3)[0], np.clip(goals[0, 1] - b[0], -1.5, 1.5), rtol=1e-6
    )
    # the flight-log helper: float64, the same reduction
    np.testing.assert_allclose(side_means(command, members), expected["sides"], rtol=1e-12)


def test_compiled_reads_are_checked():
    x = np.zeros((2, 3))
    with pytest.raises(ValueError, match="takes 2 source"):
        CompiledRead(WRAPPED_DIFFERENCE, (x,))
    with pytest.raises(ValueError, match="C-contiguous float64"):
        CompiledRead(COPY, (x.astype(np.float32),))
    with pytest.raises(ValueError, match="C-contiguous float64"):
        CompiledRead(COPY, (np.zeros((3, 2)).T,))
    with pytest.raises(ValueError, match="table is needed"):
        CompiledRead(SIDE_MEANS, (x,))
    with pytest.raises(ValueError, match="unknown compiled-read code"):
        CompiledRead(99, (x,))
    with pytest.raises(ValueError, match="3 rows for 2 vehicles"):
        ObservationReadout([("c", 3, CompiledRead(COPY, (np.zeros((3, 3)),)))], 2)


class _PositionSetpoint(Channel):
    """The position loop's setpoint, m: a user's channel read by the compiled readout."""

    name, columns, low, high = "position_setpoint_test", ("sp_x", "sp_y", "sp_z"), -10.0, 10.0

    def compiled(self):
        return CompiledRead(COPY, (self.sim.position_sp,))


def test_a_users_compiled_channel_is_read_with_the_built_ins():
    register(_PositionSetpoint)
    try:
        config = {"observations": {"channels": ["motor", "acc", "position_setpoint_test"]}}
        single = gym.make("IPEGround-v0", config=config)
        vec = gym.make_vec("IPEGround-v0", num_envs=2, vectorization_mode="vector_entry_point", config=config)
        obs, _ = single.reset(seed=1)
        vobs, _ = vec.reset(seed=1)
        for _ in range(3):
            obs, *_ = single.step(np.array([0.5, 0.0, 0.2], np.float32))
            vobs, *_ = vec.step(np.tile([0.5, 0.0, 0.2], (2, 1)).astype(np.float32))
        sim = single.unwrapped.simulator
        np.testing.assert_array_equal(obs["position_setpoint_test"], sim.position_sp[0].astype(np.float32))
        np.testing.assert_array_equal(vobs["position_setpoint_test"][0], obs["position_setpoint_test"])
        assert vobs["position_setpoint_test"].shape == (2, 3) and vobs["position_setpoint_test"].flags.c_contiguous
        with pytest.raises(ValueError, match="must implement read"):

            class _Nothing(Channel):
                name, columns = "nothing_test", ("x",)

            register(_Nothing)
    finally:
        REGISTRY.unregister("channel", _PositionSetpoint.name)
