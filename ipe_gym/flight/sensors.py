"""Sensor noise models: the IMU (white noise plus a per-episode bias) and motion capture (white
noise, fixed latency, fixed rate). Standard deviations are the config values times ``noise_scale``;
random numbers come from the caller (the env's seeded generator)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from ipe_gym.config import positive


@dataclass(frozen=True)
class ImuNoise:
    gyro_noise: float  # rad/s
    gyro_bias: float  # rad/s
    acc_noise: float  # m/s^2
    acc_bias: float  # m/s^2


@dataclass(frozen=True)
class MocapModel:
    rate_hz: float
    latency: float  # s
    position_noise: float  # m
    attitude_noise: float  # rad


def make_imu_noise(imu: Mapping[str, Any], noise_scale: float) -> ImuNoise:
    k = positive(noise_scale, "noise_scale", allow_zero=True)
    return ImuNoise(*(k * positive(imu[name], f"sensors.imu.{name}", allow_zero=True)
                      for name in ("gyro_noise", "gyro_bias", "acc_noise", "acc_bias")))


def make_mocap(mocap: Mapping[str, Any], noise_scale: float) -> MocapModel:
    k = positive(noise_scale, "noise_scale", allow_zero=True)
    return MocapModel(
        rate_hz=positive(mocap["rate_hz"], "sensors.mocap.rate_hz"),
        latency=positive(mocap["latency"], "sensors.mocap.latency", allow_zero=True),
        position_noise=k * positive(mocap["position_noise"], "sensors.mocap.position_noise", allow_zero=True),
        attitude_noise=k * positive(mocap["attitude_noise"], "sensors.mocap.attitude_noise", allow_zero=True),
    )
