"""Names of the scalar signal channels, one per element of the env's observation keys."""

from __future__ import annotations

CHANNELS: dict[str, tuple[str, ...]] = {
    "motor": ("motor_1", "motor_2", "motor_3", "motor_4"),
    "motor_pairs": ("pair_12", "pair_34", "pair_14", "pair_23"),
    "acc": ("acc_x", "acc_y", "acc_z"),
    "gyro": ("gyro_x", "gyro_y", "gyro_z"),
    "att_err": ("att_err_roll", "att_err_pitch", "att_err_yaw"),
}
ALL_CHANNELS: tuple[str, ...] = tuple(name for names in CHANNELS.values() for name in names)
