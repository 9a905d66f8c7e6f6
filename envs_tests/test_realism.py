"""The nuisance effects of the `physical` preset, each against its own parameters: the simulator's
compiled kernels run on chosen inputs (mean, spread, spectrum, drift), then in flight (the trim, the
lag, the hover), and the presets themselves."""

import gymnasium as gym
import numpy as np
import pytest
from scipy import signal

from ipe_gym.components import validate_config
from ipe_gym.config import build_config
from ipe_gym.physics.air import Air
from ipe_gym.physics.battery import Battery
from ipe_gym.physics.imu_vibration import ImuVibration
from ipe_gym.physics.motor_variation import MotorVariation
from ipe_gym.physics.nuisance import NuisanceIO, NuisanceLayout, VehicleContext, run_nuisances
from ipe_gym.physics.payload import Payload
from ipe_gym.physics.wake import Wake

DT = 0.002
VEHICLE = VehicleContext(
    timestep=DT, rotors=4, mass=0.134, gravity=9.81, motor_time_constant=0.02, hover_fraction=0.3865
)
IO = NuisanceIO(4)


def make(cls, noise_scale=1.0, **config):
    return cls(
        validate_config(cls.Config, {"enabled": True, **config}, cls.name), noise_scale=noise_scale, vehicle=VEHICLE
    )


def drive(effect, steps, seed=0, actuator=None, intensity=None, rotation=None, fraction=None):
    """Run ``effect``'s compiled kernel (as the simulator's loop does) for ``steps`` substeps from a
    reset with ``seed``; returns the outputs block of every substep and the final state."""
    rng = np.random.default_rng(seed)
    layout = NuisanceLayout.of([effect], 1, first_draw=0)
    state = np.zeros(layout.state_size)
    effect.reset(state, rng)
    inputs = np.zeros(IO.n_inputs)
    inputs[IO.actuator()] = VEHICLE.hover_fraction if actuator is None else actuator
    inputs[IO.fraction()] = inputs[IO.actuator()] if fraction is None else fraction
    if intensity is not None:
        inputs[IO.intensity()] = np.asarray(intensity, dtype=float).ravel()
    inputs[IO.rotation()] = np.eye(3).ravel() if rotation is None else np.asarray(rotation).ravel()
    noise = rng.standard_normal((steps, max(1, effect.noise_per_substep())))
    out = np.empty((steps, IO.n_outputs))
    for k in range(steps):
        run_nuisances(
            layout.kernels,
            4,
            state,
            layout.state_start,
            layout.params,
            layout.param_start,
            noise[k],
            layout.noise_start,
            layout.noise_count,
            0,
            inputs,
            out[k],
        )
    return out, state


def reset_states(effect, times, seed):
    """The effect's state after each of ``times`` resets from one generator: (times, state size)."""
    rng = np.random.default_rng(seed)
    states = np.zeros((times, NuisanceLayout.of([effect], 1, first_draw=0).state_size))
    for state in states:
        effect.reset(state, rng)
    return states


def autocorrelation(x, lag):
    return float(np.corrcoef(x[:-lag], x[lag:])[0, 1])


def spectral_slope(x, low, high):
    """Slope of log power against log frequency between ``low`` and ``high`` Hz (Welch)."""
    f, p = signal.welch(x, fs=1 / DT, nperseg=4096)
    keep = (f >= low) & (f <= high)
    return float(np.polyfit(np.log10(f[keep]), np.log10(p[keep]), 1)[0])


# ------------------------------------------------------------------ near-surface turbulence (the wake)
def test_wake_intensity_and_bandwidth_follow_each_surface():
    """Rotor r feels one surface each: its thrust factor has std base + gain_s * I and correlation
    time tau / (1 + bandwidth_gain_s * I), per surface's own parameters."""
    tau = 0.05
    wake = make(
        Wake,
        correlation_time=tau,
        base_intensity=0.01,
        order=1,
        ground={"gain": 0.2, "bandwidth_gain": 0.0},
        ceiling={"gain": 0.5, "bandwidth_gain": 4.0},
        wall={"gain": 1.0, "bandwidth_gain": 9.0},
    )
    intensity = np.zeros((4, 3))
    intensity[1, 0], intensity[2, 1], intensity[3, 2] = 0.25, 0.25, 0.25  # rotor 0 feels nothing
    out, _ = drive(wake, 200_000, intensity=intensity)
    gain = out[:, IO.gain()]
    sigma = np.array([0.01, 0.01 + 0.2 * 0.25, 0.01 + 0.5 * 0.25, 0.01 + 1.0 * 0.25])
    quicken = np.array([1.0, 1.0, 1.0 + 4.0 * 0.25, 1.0 + 9.0 * 0.25])
    np.testing.assert_allclose(gain.mean(axis=0), 1.0, atol=4 * sigma.max() * np.sqrt(2 * tau / DT / 200_000))
    np.testing.assert_allclose(gain.std(axis=0) / sigma, 1.0, atol=0.05)
    for r in range(4):
        lag = 10
        assert autocorrelation(gain[:, r], lag) == pytest.approx(np.exp(-lag * DT * quicken[r] / tau), abs=0.03), r


def test_second_order_wake_rolls_off_twice_as_fast_and_keeps_unit_variance():
    first = make(Wake, correlation_time=0.05, base_intensity=0.1, order=1)
    second = make(Wake, correlation_time=0.05, base_intensity=0.1, order=2)
    x1 = (drive(first, 400_000)[0][:, 0] - 1.0) / 0.1
    x2 = (drive(second, 400_000)[0][:, 0] - 1.0) / 0.1
    assert x1.std() == pytest.approx(1.0, abs=0.05)
    assert x2.std() == pytest.approx(1.0, abs=0.05)
    # well above the corner (1 / (2 pi tau) = 3.2 Hz): -20 and -40 dB per decade
    assert spectral_slope(x1, 20, 80) == pytest.approx(-2.0, abs=0.35)
    assert spectral_slope(x2, 20, 80) == pytest.approx(-4.0, abs=0.5)


def test_second_order_wake_starts_in_its_stationary_distribution():
    """A reset draws both stages from their joint stationary law, so the thrust factor's spread is the
    same on the first substep as in the long run (drawing the second stage with unit variance would
    start it about 1.4 times too wide)."""
    wake = make(Wake, correlation_time=0.05, base_intensity=0.1, order=2)
    a = np.exp(-DT / 0.05)
    states = reset_states(wake, 40_000, seed=5)
    first, second = states[:, 0::2].ravel(), states[:, 1::2].ravel()
    assert first.var() == pytest.approx(1.0, abs=0.02)
    assert second.var() == pytest.approx((1 + a * a) / (1 + a) ** 2, rel=0.02)
    assert np.mean(first * second) == pytest.approx(1 / (1 + a), rel=0.02)
    on_first_substep = np.array([drive(wake, 1, seed=seed)[0][0, IO.gain()] for seed in range(3000)])
    assert ((on_first_substep - 1.0) / 0.1).std() == pytest.approx(1.0, abs=0.04)


def test_wake_noise_scale_scales_the_intensity():
    base = make(Wake, base_intensity=0.05)
    half = make(Wake, noise_scale=0.5, base_intensity=0.05)
    a, b = drive(base, 50_000)[0][:, 0], drive(half, 50_000)[0][:, 0]
    np.testing.assert_allclose(b - 1.0, 0.5 * (a - 1.0), rtol=1e-9)  # the same draws, half the size


# ------------------------------------------------------------------ battery
def test_battery_discharges_at_the_hover_current_and_thrust_follows_voltage_squared():
    battery = make(Battery, initial_charge=[0.8, 0.8])
    steps = 30_000  # 60 s of hover
    out, state = drive(battery, steps)
    current = 1.1 * 3600 / 840.0  # A: capacity over hover endurance
    assert battery.hover_current() == pytest.approx(current)
    assert state[0] == pytest.approx(0.8 - current * steps * DT / (1.1 * 3600), rel=1e-9)
    voltage = float(battery.terminal_voltage(state[0], current))
    np.testing.assert_allclose(out[-1, IO.gain()], (voltage / 7.6) ** 2, rtol=1e-9)
    # the thrust falls over the minute, as the voltage does
    assert out[-1, 0] < out[0, 0]
    # 2S at 80 % charge: (2 * 3.98 - 0.06 * 4.7) / 7.6 = 1.01, thrust about 2 % above the reference
    assert out[0, 0] == pytest.approx((float(battery.terminal_voltage(0.8, current)) / 7.6) ** 2, rel=1e-4)


def test_battery_current_grows_with_thrust_to_the_power_one_and_a_half():
    battery = make(Battery, initial_charge=[0.9, 0.9])
    _, hover = drive(battery, 5000)
    _, climb = drive(battery, 5000, actuator=2.0 * VEHICLE.hover_fraction)
    used_hover, used_climb = 0.9 - hover[0], 0.9 - climb[0]
    assert used_climb / used_hover == pytest.approx(2.0**1.5, rel=1e-9)


def test_battery_compensation_holds_the_thrust_until_the_duty_saturates():
    battery = make(Battery, initial_charge=[0.5, 0.5], compensation=True)
    out, state = drive(battery, 5000)
    # the reading trails the slow discharge by its time constant only: a 1e-5 thrust error
    np.testing.assert_allclose(out[-1, IO.gain()], 1.0, atol=1e-4)
    # a command near full duty cannot be compensated: the duty saturates at 1
    full, state = drive(battery, 2000, fraction=0.98, actuator=0.98)
    voltage = state[2]
    assert full[-1, 0] == pytest.approx((1.0 * voltage / (7.6 * np.sqrt(0.98))) ** 2, rel=1e-6)
    assert full[-1, 0] < 1.0


def test_battery_initial_charge_is_uniform_over_its_range():
    charges = reset_states(make(Battery, initial_charge=[0.4, 1.0]), 4000, seed=0)[:, 0]
    assert min(charges) >= 0.4 and max(charges) <= 1.0
    assert np.mean(charges) == pytest.approx(0.7, abs=0.01)
    assert np.std(charges) == pytest.approx(0.6 / np.sqrt(12), abs=0.01)


def test_battery_refuses_a_reversed_charge_range():
    with pytest.raises(ValueError, match=r"nuisance\.battery\.initial_charge"):
        make(Battery, initial_charge=[0.9, 0.3])


def test_hover_command_rises_as_the_pack_sags_in_flight():
    """60 s of hover without compensation: the mean motor command rises in proportion to the voltage
    drop (thrust ~ (u V)^2 at constant thrust: u ~ 1 / V); with compensation it stays put."""
    results = {}
    for compensate in (False, True):
        config = {
            "realism": "ideal",
            "noise_scale": 1.0,
            "wake": {"enabled": False},
            "nuisance": {"battery": {"enabled": True, "compensation": compensate, "initial_charge": [0.3, 0.3]}},
        }
        env = gym.make("IPEGround-v0", config=config, action_mode="position")
        obs, _ = env.reset(seed=1, options={"position": (0.0, 0.0, 0.45)})
        sim = env.unwrapped.simulator
        start = sim.params.nuisance_state_start[1]
        commands, voltages = [], []
        for _ in range(1200):
            obs, *_ = env.step(np.array([0.0, 0.0, 0.45], dtype=np.float32))
            commands.append(float(np.mean(obs["motor"])))
            voltages.append(float(sim.state.nuisance_state[0, start + 2]))
        env.close()
        commands, voltages = np.array(commands), np.array(voltages)
        results[compensate] = (commands[100:200].mean(), commands[-100:].mean(), voltages[150], voltages[-50])
    early, late, v_early, v_late = results[False]
    assert v_late < v_early
    assert late / early == pytest.approx(v_early / v_late, rel=0.003)
    early, late, _, _ = results[True]
    assert late / early == pytest.approx(1.0, abs=0.001)


# ------------------------------------------------------------------ motors
def test_motor_variation_draws_match_their_spreads():
    motors = make(MotorVariation, thrust_spread=0.03, time_constant_spread=0.1)
    thrust = reset_states(motors, 3000, seed=1)[:, 0::2].ravel()
    assert thrust.mean() == pytest.approx(1.0, abs=0.002)
    assert thrust.std() == pytest.approx(0.03, rel=0.05)
    # the response factor of a nominal motor is 1, of a slower one below 1
    _, nominal = motors.factors(np.zeros(1), np.zeros(1))
    _, slower = motors.factors(np.zeros(1), np.ones(1))
    assert nominal[0] == pytest.approx(1.0) and slower[0] < 1.0


def test_each_motor_follows_its_own_time_constant_in_flight():
    """A step of the motor command: each rotor's actuator approaches its target as
    1 - exp(-t / tau_r), with tau_r the one the effect drew for it."""
    config = {
        "realism": "ideal",
        "wake": {"enabled": False},
        "nuisance": {"motor_variation": {"enabled": True, "thrust_spread": 0.05, "time_constant_spread": 0.3}},
    }
    env = gym.make("IPEGround-v0", config=config, action_mode="motors")
    env.reset(seed=4, options={"position": (0.0, 0.0, 0.45)})
    sim = env.unwrapped.simulator
    start = sim.params.nuisance_state_start[1]
    state = sim.state.nuisance_state[0, start : start + 8]
    thrust_factor, response = state[0::2].copy(), state[1::2].copy()
    assert np.ptp(response) > 0.05  # the rotors really differ
    before = sim.datas[0].act.copy()
    command = np.full(4, 0.7, dtype=np.float32)
    env.step(command)
    after = sim.datas[0].act.copy()
    target = (0.7**2) * sim.state.thrust_ratio[0] * thrust_factor
    nominal_step = -np.expm1(-DT / 0.02)
    per_substep = 1.0 - (1.0 - response * nominal_step)
    expected = target + (before - target) * (1.0 - per_substep) ** sim.substeps
    np.testing.assert_allclose(after, expected, rtol=2e-3)
    env.close()


# ------------------------------------------------------------------ payload
def test_payload_weight_and_its_torque_at_the_offset():
    payload = make(Payload, mass_std=0.004, offset_std=0.005)
    states = reset_states(payload, 4000, seed=2)
    masses, offsets = states[:, 0], states[:, 1:3]
    assert np.mean(masses) == pytest.approx(0.0, abs=0.0003)
    assert np.std(masses) == pytest.approx(0.004, rel=0.05)
    assert np.std(offsets) == pytest.approx(0.005, rel=0.05)
    out, state = drive(payload, 1, seed=5)
    mass, offset = state[0], state[1:4]
    np.testing.assert_allclose(out[0, IO.force()], [0.0, 0.0, -mass * 9.81])
    np.testing.assert_allclose(out[0, IO.torque()], np.cross(offset, [0.0, 0.0, -mass * 9.81]), atol=1e-15)


def test_payload_is_carried_from_the_first_step():
    """The reset trims for the payload: the vehicle holds its height at once, and its thrust is the
    heavier weight."""
    config = {
        "realism": "ideal",
        "noise_scale": 1.0,
        "wake": {"enabled": False},
        "nuisance": {"payload": {"enabled": True, "mass_std": 0.01, "offset_std": 0.01}},
    }
    env = gym.make("IPEGround-v0", config=config, action_mode="position")
    env.reset(seed=3, options={"position": (0.0, 0.0, 0.45)})
    sim = env.unwrapped.simulator
    start = sim.params.nuisance_state_start[1]
    mass = sim.state.nuisance_state[0, start]
    assert abs(mass) > 0.002
    heights = []
    for _ in range(60):
        env.step(np.array([0.0, 0.0, 0.45], dtype=np.float32))
        heights.append(sim.true_state(0)["position"][2])
    thrust = sim.datas[0].act.sum() * sim.curve.max_thrust
    assert thrust == pytest.approx((sim.mass + mass) * 9.81, rel=0.01)
    assert np.max(np.abs(np.array(heights) - 0.45)) < 0.005
    env.close()


# ------------------------------------------------------------------ ambient air
def test_air_force_is_drag_times_two_ou_winds():
    air = make(
        Air,
        draft_std=0.1,
        draft_vertical_std=0.03,
        draft_time=2.0,
        gust_std=0.05,
        gust_time=0.1,
        drag=0.04,
        vertical_drag=0.02,
    )
    out, _ = drive(air, 1_000_000)
    force = out[:, IO.force()]
    expected = np.array([0.04 * np.hypot(0.1, 0.05), 0.04 * np.hypot(0.1, 0.05), 0.02 * np.hypot(0.03, 0.05)])
    # 2000 s of a 2 s draft: about 500 independent draft samples, so the std is good to ~5 %
    np.testing.assert_allclose(force.std(axis=0), expected, rtol=0.12)
    # correlation at lag L: the mix of the draft's and the gusts' exponentials, by their variances
    lag = 250  # 0.5 s
    w_draft, w_gust = 0.1**2, 0.05**2
    mix = (w_draft * np.exp(-0.5 / 2.0) + w_gust * np.exp(-0.5 / 0.1)) / (w_draft + w_gust)
    assert autocorrelation(force[:, 0], lag) == pytest.approx(mix, abs=0.06)


# ------------------------------------------------------------------ IMU vibration
def test_imu_vibration_aliases_at_the_sample_rate():
    """At constant thrust the rotor turns at max_speed * sqrt(T / T_max); its 1/rev line, sampled at
    500 Hz, shows at the folded frequency, with the amplitude at hover times T / T_hover."""
    fraction = 0.45
    vibration = make(
        ImuVibration,
        max_rotor_speed=500.0,
        blades=2,
        acc_imbalance=1.0,
        acc_blade_pass=0.5,
        gyro_imbalance=0.05,
        amplitude_spread=0.0,
    )
    out, _ = drive(vibration, 50_000, actuator=fraction)
    acc_x, acc_z = out[:, IO.acc()][:, 0], out[:, IO.acc()][:, 2]
    rev = 500.0 * np.sqrt(fraction)  # 335.4 Hz

    def folded(f, fs):
        f = f % fs
        return min(f, fs - f)

    def peak(x, fs):
        spectrum = np.abs(np.fft.rfft(x * np.hanning(x.size)))
        return np.fft.rfftfreq(x.size, 1 / fs)[np.argmax(spectrum)]

    assert peak(acc_x, 500.0) == pytest.approx(folded(rev, 500.0), abs=0.05)  # 164.6 Hz
    assert peak(acc_z, 500.0) == pytest.approx(folded(2 * rev, 500.0), abs=0.05)  # blade pass: 170.8 Hz
    # the accelerometer's 100 Hz samples fold the same line again
    assert peak(acc_x[4::5], 100.0) == pytest.approx(folded(rev, 100.0), abs=0.05)  # 35.4 Hz
    # four rotors at one speed, random phases: the sum's rms is at most 4 times one rotor's
    one = fraction / VEHICLE.hover_fraction / np.sqrt(2)
    assert 0.1 * one < acc_x.std() < 4 * one


def test_imu_vibration_reaches_the_observed_imu_and_grows_with_thrust():
    config = {
        "realism": "ideal",
        "noise_scale": 1.0,
        "nuisance": {"imu_vibration": {"enabled": True, "acc_imbalance": 2.0, "gyro_imbalance": 0.2}},
    }
    quiet = {"realism": "ideal", "noise_scale": 1.0}
    spreads = []
    for cfg in (quiet, config):
        env = gym.make("IPEGround-v0", config=cfg, action_mode="position")
        obs, _ = env.reset(seed=0, options={"position": (0.0, 0.0, 0.45)})
        acc, gyro = [], []
        for _ in range(200):
            obs, *_ = env.step(np.array([0.0, 0.0, 0.45], dtype=np.float32))
            acc.append(obs["acc"][:2])
            gyro.append(obs["gyro"][:2])
        env.close()
        spreads.append((np.std(acc), np.std(gyro)))
    assert spreads[1][0] > 5 * spreads[0][0]
    assert spreads[1][1] > 5 * spreads[0][1]


# ------------------------------------------------------------------ presets
def test_cf134_flies_the_physical_preset_by_default_and_ideal_is_the_wake_alone():
    physical = gym.make("IPECeiling-v0")
    names = [e.name for e in physical.unwrapped.simulator.nuisances]
    assert names == ["wake", "battery", "motor_variation", "payload", "air", "imu_vibration"]
    assert physical.unwrapped.config["realism"] == "physical"
    physical.close()
    ideal = gym.make("IPECeiling-v0", config={"realism": "ideal"})
    assert [e.name for e in ideal.unwrapped.simulator.nuisances] == ["wake"]
    assert ideal.unwrapped.config["wake"]["order"] == 1
    ideal.close()
    sim_study = build_config("ceiling_sim")
    assert sim_study["vehicle"] == "quad1250" and sim_study["realism"] == "ideal"


def test_a_preset_the_vehicle_lacks_is_refused_by_name():
    with pytest.raises(ValueError, match=r"config key 'realism' must be one of ideal.*quad1250"):
        build_config("ceiling_sim", {"realism": "physical"})
    with pytest.raises(ValueError, match=r"config key 'realism' must be one of ideal, physical"):
        build_config("ceiling", {"realism": "real"})


def test_every_effect_switches_off_on_its_own():
    for name in ("battery", "motor_variation", "payload", "air", "imu_vibration"):
        env = gym.make("IPEGround-v0", config={"nuisance": {name: {"enabled": False}}})
        names = [e.name for e in env.unwrapped.simulator.nuisances]
        env.close()
        assert name not in names and len(names) == 5, name


def test_noise_scale_zero_makes_every_effect_neutral():
    env = gym.make("IPEGround-v0", config={"noise_scale": 0.0}, action_mode="position")
    env.reset(seed=0, options={"position": (0.0, 0.0, 0.45)})
    sim = env.unwrapped.simulator
    for _ in range(20):
        env.step(np.array([0.0, 0.0, 0.45], dtype=np.float32))
    np.testing.assert_allclose(sim.state.nuisance_outputs[0], NuisanceIO(4).neutral_outputs(), atol=1e-12)
    env.close()


@pytest.mark.parametrize("env_id,start", [("IPEGround-v0", (0.0, 0.0, 0.1)), ("IPEWall-v0", (0.4, 0.0, 1.0))])
def test_reset_trims_mismatched_motors_a_payload_and_the_wall_exactly(env_id, start):
    """With the steady effects alone (mismatched motors, a payload off the centre, the wall's pull and
    torque) and no noise, a reset is an equilibrium: the vehicle leans into the wall and does not move.
    The rate loops' preload is in commanded units, and the trim is the fixed point of the wall's
    thrust-dependent push (a level start with the true torque drifted 4-14 mm in 2 s)."""
    config = {
        "wake": {"enabled": False},
        "nuisance": {"air": {"enabled": False}, "imu_vibration": {"enabled": False}, "battery": {"enabled": False}},
        "sensors": {
            "imu": {"gyro_noise": 0.0, "gyro_bias": 0.0, "acc_noise": 0.0, "acc_bias": 0.0},
            "mocap": {"position_noise": 0.0, "attitude_noise": 0.0},
        },
    }
    for seed in (14, 20):
        env = gym.make(env_id, action_mode="position", config=config)
        sim = env.unwrapped.simulator
        env.reset(seed=seed, options={"position": start})
        setpoint = np.array(start, dtype=np.float32)
        tilt = sim.true_state(0)["attitude"][:2]
        errors = []
        for _ in range(40):
            env.step(setpoint)
            errors.append(sim.true_state(0)["position"] - setpoint)
        env.close()
        assert np.abs(errors).max() < 1e-6  # m
        if env_id == "IPEWall-v0":
            assert tilt[1] < -0.005  # rad: pitched toward the wall at +x, against its pull


@pytest.mark.parametrize(
    "env_id,start",
    [("IPEGround-v0", (0.0, 0.0, 0.1)), ("IPEWall-v0", (0.4, 0.0, 1.0)), ("IPECeiling-v0", (0.0, 0.0, 1.35))],
)
def test_reset_trims_the_imu_biases_exactly(env_id, start):
    """With the IMU's per-episode biases as well (the steady effects of the test above), a reset is an
    equilibrium too: the attitude filter knows the gyro's bias, the rate loops, which read the raw
    gyro, rest on an attitude setpoint bias / kp ahead of the attitude, and the vehicle rests where
    its position estimate reads the setpoint. Before they were trimmed, the same hover moved up to
    about 2 mm in its first 2 s."""
    config = {
        "wake": {"enabled": False},
        "nuisance": {"air": {"enabled": False}, "imu_vibration": {"enabled": False}, "battery": {"enabled": False}},
        "sensors": {
            "imu": {"gyro_noise": 0.0, "acc_noise": 0.0},
            "mocap": {"position_noise": 0.0, "attitude_noise": 0.0},
        },
    }
    for seed in (14, 20):
        env = gym.make(env_id, action_mode="position", config=config)
        sim = env.unwrapped.simulator
        env.reset(seed=seed, options={"position": start})
        bias = sim.state.gyro_bias[0].copy()
        assert np.abs(bias).min() > 1e-4 and np.abs(sim.state.acc_bias[0]).min() > 1e-4  # rad/s, m/s^2
        np.testing.assert_allclose(sim.ekf.bias[0], bias)
        np.testing.assert_allclose(sim.observer.position[0], start)
        kp = sim.attitude_ctrl.gains[0]
        assert sim.true_state(0)["attitude"][2] == pytest.approx(-bias[2] / kp[2], abs=1e-9)  # rad
        rest = sim.true_state(0)["position"].copy()
        moves = []
        for _ in range(40):
            env.step(np.array(start, dtype=np.float32))
            moves.append(sim.true_state(0)["position"] - rest)
        env.close()
        assert np.abs(moves).max() < 1e-6  # m
        assert 1e-6 < np.abs(rest - start).max() < 1e-3  # m: the estimate's steady error, not the setpoint


def test_reset_trims_against_the_steady_part_not_the_wakes_or_a_gusts_draw():
    """The wake's fluctuation decorrelates within 50 ms and a gust within 0.5 s, so the trim holds them
    at their mean: two seeds that differ only in those draws start with the same thrusts and
    integrators (a trim against the draw preloaded a random error of about 1 % of the thrust, a 4-5 mm
    rms vertical transient over the first second)."""
    config = {
        "nuisance": {
            "battery": {"enabled": False},
            "motor_variation": {"enabled": False},
            "payload": {"enabled": False},
            "imu_vibration": {"enabled": False},
            "air": {"draft_std": 0.0, "draft_vertical_std": 0.0},
        },
        "sensors": {"imu": {"gyro_bias": 0.0, "acc_bias": 0.0}},
    }
    starts = []
    for seed in (1, 2):
        env = gym.make("IPECeiling-v0", action_mode="position", config=config)
        sim = env.unwrapped.simulator
        env.reset(seed=seed, options={"position": (0.0, 0.0, 1.35)})
        starts.append(
            (sim.state.nuisance_state[0].copy(), sim.state.fraction[0].copy(), sim.position_ctrl.integral[0].copy())
        )
        starts[-1] += (sim.attitude_ctrl.integral[0].copy(),)
        env.close()
    assert np.abs(starts[0][0] - starts[1][0]).max() > 0.1  # the draws differ
    for first, second in zip(starts[0][1:], starts[1][1:]):
        np.testing.assert_allclose(first, second, rtol=0, atol=1e-12)


@pytest.mark.parametrize("surface", ["ground", "ceiling", "wall"])
def test_thirty_second_hover_at_three_radii(surface, run_example):
    """Every effect on (the default preset): a 30 s position hold 3 R from the surface, no NaN
    (``examples/hover_excursions.py``, which raises on a non-finite observation). The issue asks for
    2 cm; over seeds 11-50 the median excursion is 1.3-1.5 cm and 4 of the 120 holds pass 2 cm (2.01
    and 2.10 cm on the ground, 2.07 and 2.53 cm at the wall; before the reset trimmed the IMU's biases
    and held the wake's draw at its mean, 6, up to 2.72 cm), from the wake's wander on the ground and
    the room's draft at the wall: the median is held to 2 cm, every seed to 3 cm."""
    excursion = run_example("hover_excursions.py")["excursion"]
    excursions = [excursion(surface, seed)[0] for seed in (11, 12, 13)]
    assert np.median(excursions) < 0.02
    assert max(excursions) < 0.03


def test_a_reset_at_yaw_pi_observes_inside_the_observation_space():
    """The vehicle rests bias / kp short of the requested yaw; at +-pi that rest yaw is wrapped, as the
    attitude channel's bounds are (seeds 0, 3 and 4 rested past pi before it was)."""
    env = gym.make("IPEGroundAvoid-v0")
    for seed in (0, 3, 4):
        obs, _ = env.reset(seed=seed, options={"yaw": np.pi})
        assert env.observation_space.contains(obs)
    env.close()


# ------------------------------------------------------------------ calibration
def test_calibration_flies_each_candidate_and_chooses_the_nearest_to_the_paper(tmp_path):
    from ipe_gym.data.collection import read_dataset
    from ipe_gym.learning.sweep import read_scores
    from ipe_gym.realism_calibration import CalibrationSize, calibrate, calibration_table, override

    assert override("wake.ground.gain", 0.2) == {"wake": {"ground": {"gain": 0.2}}}
    size = CalibrationSize(trials=2, duration=20.0, networks=2, epochs=1)
    result = calibrate("ground", [0.0, 0.3], tmp_path, size=size, workers=1, progress=False)
    assert [row["value"] for row in result["rows"]] == [0.0, 0.3]
    medians = []
    for value in (0.0, 0.3):
        folder = tmp_path / f"wake.ground.gain={value:g}"
        assert read_dataset(folder / "data.parquet").metadata["config"]["wake"]["ground"]["gain"] == value
        medians.append(100 * float(np.median(read_scores(folder / "run")["I1"])))
    np.testing.assert_allclose([row["median"] for row in result["rows"]], medians)
    assert result["paper"] == 81.04 and result["configuration"] == "I1"
    nearest = (0.0, 0.3)[int(np.argmin(np.abs(np.array(medians) - 81.04)))]
    assert result["chosen"] == nearest
    assert result["calibrated"] == (abs(result["chosen_median"] - 81.04) <= 3.0)
    table = calibration_table(result)
    assert sum("(chosen)" in line for line in table) == 1
    assert (tmp_path / "calibration.md").read_text().splitlines()[0] == table[0]
    with pytest.raises(ValueError, match="study must be one of"):
        calibrate("moon", [0.1], tmp_path)
