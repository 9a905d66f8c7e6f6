"""Sensor noise models: the IMU (white noise plus a per-episode bias) and motion capture (white
noise, fixed latency, fixed rate). Standard deviations are the config values times ``noise_scale``;
random numbers come from the caller (the env's seeded generator)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ipe_gym.components import ComponentConfig, NonNegative, Positive, validate_config
from ipe_gym.config import checked_noise_scale


class ImuConfig(ComponentConfig):
    """``sensors.imu``: standard deviations before ``noise_scale``."""

    gyro_noise: NonNegative  # rad/s per sample
    gyro_bias: NonNegative  # rad/s, std of the per-episode constant bias
    acc_noise: NonNegative  # m/s^2 per sample
    acc_bias: NonNegative  # m/s^2, std of the per-episode constant bias


class MocapConfig(ComponentConfig):
    """``sensors.mocap``."""

    rate_hz: Positive
    latency: NonNegative  # s
    position_noise: NonNegative  # m
    attitude_noise: NonNegative  # rad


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


def make_imu_noise(imu: Mapping[str, Any], scale: float) -> ImuNoise:
    k, c = checked_noise_scale(scale), validate_config(ImuConfig, imu, "sensors.imu")
    return ImuNoise(k * c.gyro_noise, k * c.gyro_bias, k * c.acc_noise, k * c.acc_bias)


def make_mocap(mocap: Mapping[str, Any], scale: float) -> MocapModel:
    k, c = checked_noise_scale(scale), validate_config(MocapConfig, mocap, "sensors.mocap")
    return MocapModel(
        rate_hz=c.rate_hz, latency=c.latency, position_noise=k * c.position_noise, attitude_noise=k * c.attitude_noise
    )
