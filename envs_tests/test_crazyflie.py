"""Real Crazyflie logs into the dataset pipeline (ipe_gym.data.crazyflie, ``ipe-gym import crazyflie``).

No real log ships: the logs here are written from simulated flights by the module's writers, with
the inverse of the documented mapping spelled out below (PWM = u x 65535, acc in g, gyro in deg/s,
the EKF pitch inverted, the pose as a quaternion), so an import must give back the flight.
"""

import struct
import zlib

import mujoco
import numpy as np
import pytest

from ipe_gym.cli import main
from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.data.crazyflie import (
    ACC_VARIABLES,
    ESTIMATE_VARIABLES,
    FIXED_FREQUENCY_EVENT,
    GYRO_VARIABLES,
    MOCAP_VARIABLES,
    MOTOR_VARIABLES,
    UsdEvent,
    decode_usd_log,
    import_crazyflie,
    write_cfclient_csv,
    write_usd_log,
)
from ipe_gym.features.channels import ALL_CHANNELS
from ipe_gym.flight.rotations import quat_from_euler

LOG_CLOCK = 12.5  # s: the Crazyflie's clock when the flight starts (logs never start at 0)
SENSORS = (*MOTOR_VARIABLES, *ACC_VARIABLES, *GYRO_VARIABLES, *ESTIMATE_VARIABLES)


def crazyflie_variables(rows: dict) -> dict[str, np.ndarray]:
    """What a Crazyflie would log for dataset rows: the documented mapping, inverted."""
    true = np.stack([rows["roll"], rows["pitch"], rows["yaw"]], axis=1)
    estimate = true + np.stack([rows[f"att_err_{a}"] for a in ("roll", "pitch", "yaw")], axis=1)
    quat = quat_from_euler(true)  # w, x, y, z
    out = {f"motor.m{r}": np.round(rows[f"motor_{r}"].astype(float) * 65535) for r in range(1, 5)}
    out.update({f"acc.{a}": rows[f"acc_{a}"] / 9.81 for a in "xyz"})
    out.update({f"gyro.{a}": np.degrees(rows[f"gyro_{a}"]) for a in "xyz"})
    out.update(
        {
            "stateEstimate.roll": np.degrees(estimate[:, 0]),
            "stateEstimate.pitch": -np.degrees(estimate[:, 1]),
            "stateEstimate.yaw": np.degrees(estimate[:, 2]),
        }
    )
    out.update(
        {
            "locSrv.x": rows["x"],
            "locSrv.y": rows["y"],
            "locSrv.z": rows["z"],
            "locSrv.qx": quat[:, 1],
            "locSrv.qy": quat[:, 2],
            "locSrv.qz": quat[:, 3],
            "locSrv.qw": quat[:, 0],
        }
    )
    return out


def trial_rows(data, trial: int) -> dict:
    mask = data.columns["trial"] == trial
    return {name: values[mask] for name, values in data.columns.items()}


def write_csv(path, variables: dict, time: np.ndarray, names=None):
    names = list(names or variables)
    return write_cfclient_csv(path, names, time, np.stack([variables[n] for n in names], axis=1))


def write_usd(path, variables: dict, time: np.ndarray, version: int = 2, close: bool = True):
    """The sensors in the fixed-frequency event (motor PWM as uint16), the pose in an estPose event."""
    sensors = UsdEvent(
        FIXED_FREQUENCY_EVENT[0],
        FIXED_FREQUENCY_EVENT[1],
        tuple((n, "H" if n in MOTOR_VARIABLES else "f") for n in SENSORS),
        time,
        np.stack([variables[n] for n in SENSORS], axis=1),
    )
    pose = UsdEvent(
        "estPose",
        7,
        tuple((n, "f") for n in MOCAP_VARIABLES),
        time,
        np.stack([variables[n] for n in MOCAP_VARIABLES], axis=1),
    )
    return write_usd_log(path, [sensors, pose], version=version, close=close)


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Three simulated ceiling flights, and their logs in the three forms: a uSD log, a cfclient
    CSV file and a cfclient session folder (the sensors and the pose in two block files)."""
    folder = tmp_path_factory.mktemp("crazyflie")
    path = collect(
        "IPECeiling-v0",
        folder / "sim.parquet",
        trials=3,
        duration=8.0,
        seed=3,
        workers=1,
        progress=False,
        trajectory_params={"period": 8.0, "near": 1.3, "far": 6.3},
    )
    sim = read_dataset(path)
    logs = []
    for trial in range(3):
        rows = trial_rows(sim, trial)
        variables, time = crazyflie_variables(rows), LOG_CLOCK + rows["time"]
        if trial == 0:
            logs.append(write_usd(folder / "log00", variables, time))
        elif trial == 1:
            logs.append(write_csv(folder / "flight1.csv", variables, time))
        else:
            session = folder / "20260101T10-00-00"
            session.mkdir()
            write_csv(session / "sensors-20260101T10-00-01.csv", variables, time, SENSORS)
            write_csv(session / "pose-20260101T10-00-01.csv", variables, time, MOCAP_VARIABLES)
            logs.append(session)
    real = import_crazyflie(logs, "ceiling", folder / "real.parquet")
    return folder, sim, logs, read_dataset(real), real


def test_the_decoder_reads_the_published_byte_layout():
    """Bytes laid out by hand from the format (not by write_usd_log): header, two records, CRC."""
    header = struct.pack("<BHH", 0xBC, 2, 1) + struct.pack("<H", 0xFFFF) + b"fixedFrequency\0" + struct.pack("<H", 2)
    header += b"acc.z(f)\0motor.m1(H)\0"
    records = struct.pack("<HQfH", 0xFFFF, 1_500_000, 1.25, 40000) + struct.pack("<HQfH", 0xFFFF, 1_502_000, -0.5, 7)
    data = header + records
    version, events, truncated = decode_usd_log(data + struct.pack("<I", zlib.crc32(data)))
    assert version == 2 and not truncated
    event = events["fixedFrequency"]
    np.testing.assert_array_equal(event["timestamp"], [1.5, 1.502])  # us -> s
    np.testing.assert_array_equal(event["acc.z"], [1.25, -0.5])
    np.testing.assert_array_equal(event["motor.m1"], [40000, 7])
    # version 1: uint32 millisecond timestamps
    v1 = struct.pack("<BHH", 0xBC, 1, 1) + struct.pack("<H", 3) + b"estPose\0" + struct.pack("<H", 1) + b"locSrv.x(f)\0"
    v1 += struct.pack("<HIf", 3, 2500, 0.75)
    _, events, _ = decode_usd_log(v1 + struct.pack("<I", zlib.crc32(v1)))
    np.testing.assert_array_equal(events["estPose"]["timestamp"], [2.5])
    np.testing.assert_array_equal(events["estPose"]["locSrv.x"], [0.75])


def test_an_imported_flight_gives_back_the_simulated_one(flights):
    """Each log form round-trips the channels and the labels within the formats' rounding."""
    _, sim, _, real, _ = flights
    assert real.metadata["source"] == "crazyflie" and real.metadata["control_frequency"] == 20.0
    assert [log["format"] for log in real.metadata["logs"]] == ["usd-v2", "cfclient-csv", "cfclient-csv"]
    assert set(real.columns) == set(sim.columns)  # the simulator's schema
    for trial in range(3):
        want, got = trial_rows(sim, trial), trial_rows(real, trial)
        assert len(got["step"]) == len(want["step"])
        np.testing.assert_allclose(got["time"], want["time"], atol=1e-9)
        single = trial == 0  # the uSD log stores float32
        for name in ALL_CHANNELS:
            tolerance = 1e-5 if name.startswith(("motor", "pair")) else (2e-4 if single else 1e-6)
            np.testing.assert_allclose(got[name], want[name], atol=tolerance, err_msg=f"trial {trial} {name}")
        for name in ("x", "y", "z", "roll", "pitch", "yaw"):
            np.testing.assert_allclose(got[name], want[name], atol=1e-6 if single else 1e-9, err_msg=name)
        assert np.all(np.isnan(got["thrust_ratio_1"])) and not got["collision"].any()
        # velocity: central differences of the 20 Hz positions against the true velocity
        np.testing.assert_allclose(got["vz"][1:-1], want["vz"][1:-1], atol=0.01)


def test_distances_agree_with_the_simulators_for_the_same_pose(flights):
    """The CSV logs carry the pose exactly (float64): the labels are the simulated dataset's. Row 0
    is the reset pose, where the simulator casts its rays at the recorded pose: equal to rounding.
    Later rows' rays were cast one 2 ms substep before the recorded pose: within that motion."""
    _, sim, _, real, _ = flights
    near = 0
    for trial in (1, 2):
        want, got = trial_rows(sim, trial), trial_rows(real, trial)
        for name in ("d_ground", "d_ceiling", "d_wall", "wall_dir_x", "wall_dir_y"):
            assert got[name][0] == pytest.approx(want[name][0], abs=1e-9), name
            np.testing.assert_allclose(got[name], want[name], atol=1e-3, err_msg=name)
        near += int(np.sum(got["d_ceiling"] < 0.1))
    assert near > 50  # the flights come close to the plate: the check bites where the labels vary


def test_a_tilted_pose_gives_the_simulators_distances_and_the_offset_moves_it(tmp_path):
    """Poses near a wall with roll, pitch and yaw: the importer's labels equal the simulator's own
    ray code (FlightSimulator.sense) at the same qpos. A wrong pitch sign, quaternion order or
    frame would move the hubs by millimetres. The motion-capture pivot sits 3 cm above the body
    origin here, which pose_offset takes back."""
    from ipe_gym.envs.base import IPEEnv
    from ipe_gym.physics.effects import nearest_wall_direction

    euler = np.radians([[12.0, -9.0, 25.0], [-15.0, 10.0, -160.0], [5.0, 18.0, 95.0], [0.0, 0.0, 0.0]])
    position = np.array([[0.37, 0.05, 0.6], [0.37, -0.1, 0.15], [0.38, 0.2, 1.0], [0.0, 0.0, 0.005]])
    wall = IPEEnv(scene="wall")
    sim = wall.simulator
    expected_distance, expected_direction = [], []
    for p, e in zip(position, euler, strict=True):
        d = sim.datas[0]
        d.qpos[:3], d.qpos[3:7] = p, quat_from_euler(e)
        effects = sim.sense(0)
        expected_distance.append(effects.distance[0])
        offset = sim.scene.ray_sensor_offset
        expected_direction.append(
            nearest_wall_direction(
                d.sensordata[offset : offset + sim.scene.layout.n_values], d.xmat[sim.body_id], sim.scene.layout
            )
        )
    wall.close()
    quat = quat_from_euler(euler)
    rotation = np.array([mujoco_rotation(q) for q in quat])
    pivot = position + rotation @ np.array([0.0, 0.0, 0.03])
    rows = {
        "roll": euler[:, 0],
        "pitch": euler[:, 1],
        "yaw": euler[:, 2],
        "x": pivot[:, 0],
        "y": pivot[:, 1],
        "z": pivot[:, 2],
        **{f"att_err_{a}": np.zeros(4) for a in ("roll", "pitch", "yaw")},
        **{f"motor_{r}": np.full(4, 0.6) for r in range(1, 5)},
        **{f"acc_{a}": np.zeros(4) for a in "xyz"},
        **{f"gyro_{a}": np.zeros(4) for a in "xyz"},
    }
    log = write_csv(tmp_path / "tilted.csv", crazyflie_variables(rows), LOG_CLOCK + np.arange(4) / 20)
    got = read_dataset(import_crazyflie([log], "wall", tmp_path / "t.parquet", pose_offset=(0, 0, -0.03)))
    distance = np.stack([got.columns[f"d_{s}"] for s in ("ground", "ceiling", "wall")], axis=1)
    np.testing.assert_allclose(distance, expected_distance, atol=1e-9)
    assert np.min(distance[:3, 2]) < 0.1  # the wall is in range of the tilted poses
    direction = np.stack([got.columns[f"wall_dir_{a}"] for a in "xyz"], axis=1)
    np.testing.assert_allclose(direction, expected_direction, atol=1e-9)
    np.testing.assert_allclose(got.columns["roll"], euler[:, 0], atol=1e-9)
    np.testing.assert_allclose(got.columns["pitch"], euler[:, 1], atol=1e-9)
    assert got.columns["collision"].tolist() == [False, False, False, True]  # 5 mm up: the body is in the floor
    plain = read_dataset(import_crazyflie([log], "wall", tmp_path / "p.parquet"))
    assert np.abs(plain.columns["d_ground"] - distance[:, 0]).max() > 0.02  # without the offset: 3 cm off


def mujoco_rotation(quat: np.ndarray) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, quat)
    return out.reshape(3, 3)


def test_idle_rows_before_take_off_are_left_out(tmp_path, flights):
    _, sim, _, _, _ = flights
    rows = trial_rows(sim, 0)
    variables, time = crazyflie_variables(rows), LOG_CLOCK + rows["time"]
    idle = 10
    padded = {
        n: np.concatenate([np.zeros(idle) if n.startswith("motor") else np.full(idle, v[0]), v])
        for n, v in variables.items()
    }
    padded_time = np.concatenate([time[0] - (idle - np.arange(idle)) / 20, time])
    log = write_csv(tmp_path / "idle.csv", padded, padded_time)
    got = read_dataset(import_crazyflie([log], "ceiling", tmp_path / "i.parquet"))
    assert len(got) == len(rows["step"])
    assert got.metadata["logs"][0]["log_time"][0] == pytest.approx(time[0])


def test_the_train_and_evaluate_commands_run_on_imported_flights(flights, capsys):
    folder, _, _, _, real = flights
    run = folder / "run"
    assert (
        main(
            ["train", "--data", str(real), "--configs", "I1,I3", "--networks", "2", "--epochs", "1", "--out", str(run)]
        )
        == 0
    )
    assert "I3" in capsys.readouterr().out
    assert main(["evaluate", str(run)]) == 0
    assert (run / "report.json").is_file()


def test_a_baseline_fits_on_an_imported_obstacle_free_flight(flights, tmp_path, cli_error, capsys):
    """``baseline --data``: real obstacle-free flights give the baseline the information inputs need."""
    from ipe_gym.features.baseline import GaussianBaseline

    folder, sim, _, _, real = flights
    rows = dict(trial_rows(sim, 0), z=np.full(len(trial_rows(sim, 0)["z"]), 1.0))  # 1 m above an empty floor
    log = write_csv(tmp_path / "free.csv", crazyflie_variables(rows), LOG_CLOCK + rows["time"])
    free = import_crazyflie([log], "ground", tmp_path / "free.parquet")
    assert read_dataset(free).metadata["surface"] == "ground"
    out = tmp_path / "baseline.json"
    assert main(["baseline", "--data", str(free), "--out", str(out)]) == 0
    baseline, columns = GaussianBaseline.load(out), read_dataset(free).columns
    np.testing.assert_allclose(baseline.mean, [columns[c].astype(float).mean() for c in ALL_CHANNELS])
    np.testing.assert_allclose(baseline.std, [columns[c].astype(float).std(ddof=1) for c in ALL_CHANNELS])
    assert baseline.provenance["source"] == "crazyflie" and baseline.vehicle == "cf134"
    message = cli_error(["baseline", "--data", str(real), "--out", str(tmp_path / "near.json")])
    assert "of the ceiling" in message and str(real) in message  # the ceiling flights are no baseline
    flying = ["baseline", "--data", str(free), "--trials", "3", "--out", str(tmp_path / "x.json")]
    assert "--trials does not apply with --data" in cli_error(flying)
    assert not (tmp_path / "near.json").exists() and not (tmp_path / "x.json").exists()
    assert (
        main(
            [
                "train",
                "--data",
                str(real),
                "--configs",
                "I4",
                "--networks",
                "2",
                "--epochs",
                "1",
                "--baseline",
                str(out),
                "--out",
                str(tmp_path / "run"),
            ]
        )
        == 0
    )
    assert "I4" in capsys.readouterr().out


def test_the_cli_imports_several_logs_as_trials(flights, tmp_path, capsys):
    _, sim, logs, real, _ = flights
    out = tmp_path / "cli.parquet"
    assert main(["import", "crazyflie", str(logs[1]), str(logs[0]), "--scene", "ceiling", "--out", str(out)]) == 0
    got = read_dataset(out)
    assert np.unique(got.columns["trial"]).tolist() == [0, 1]
    first = got.columns["trial"] == 0
    same = real.columns["trial"] == 1
    np.testing.assert_array_equal(got.columns["d_ceiling"][first], real.columns["d_ceiling"][same])
    assert got.metadata["surface"] == "ceiling"
    assert str(out) in capsys.readouterr().out


# ------------------------------------------------------------------ refused logs
@pytest.fixture
def one_flight(flights):
    _, sim, _, _, _ = flights
    rows = trial_rows(sim, 0)
    return crazyflie_variables(rows), LOG_CLOCK + rows["time"]


def test_a_truncated_usd_log_is_refused_unless_allowed(tmp_path, one_flight, cli_error):
    variables, time = one_flight
    whole = write_usd(tmp_path / "whole", variables, time).read_bytes()
    cut = tmp_path / "cut"
    cut.write_bytes(whole[: len(whole) * 2 // 3])  # power lost mid-flight: inside a record, no CRC
    out = tmp_path / "out.parquet"
    message = cli_error(["import", "crazyflie", str(cut), "--scene", "ceiling", "--out", str(out)])
    assert str(cut) in message and "is truncated" in message and "--allow-truncated" in message
    assert not out.exists()
    assert main(["import", "crazyflie", str(cut), "--scene", "ceiling", "--out", str(out), "--allow-truncated"]) == 0
    kept = read_dataset(out)
    assert 0 < len(kept) < len(time) - 10 and kept.metadata["logs"][0]["truncated"]
    unclosed = write_usd(tmp_path / "unclosed", variables, time, close=False)  # logging never stopped
    assert "without the CRC" in cli_error(
        ["import", "crazyflie", str(unclosed), "--scene", "ceiling", "--out", str(tmp_path / "u.parquet")]
    )
    damaged = bytearray(whole)
    damaged[len(whole) // 2] ^= 0xFF
    (tmp_path / "damaged").write_bytes(bytes(damaged))
    assert "CRC does not match" in cli_error(
        ["import", "crazyflie", str(tmp_path / "damaged"), "--scene", "ceiling", "--out", str(tmp_path / "d.parquet")]
    )


def test_a_truncated_csv_log_is_refused_unless_allowed(tmp_path, one_flight, cli_error):
    variables, time = one_flight
    text = write_csv(tmp_path / "whole.csv", variables, time).read_text()
    cut = tmp_path / "cut.csv"
    cut.write_text(text[: len(text) - 7])
    message = cli_error(["import", "crazyflie", str(cut), "--scene", "ceiling", "--out", str(tmp_path / "o.parquet")])
    assert str(cut) in message and "is truncated" in message
    import_crazyflie([cut], "ceiling", tmp_path / "o.parquet", allow_truncated=True)
    assert len(read_dataset(tmp_path / "o.parquet")) == len(time) - 1


def test_a_missing_channel_is_named_and_rename_maps_a_log_name(tmp_path, one_flight, cli_error):
    variables, time = one_flight
    names = [n for n in variables if n != "locSrv.qw"]
    log = write_csv(tmp_path / "no_qw.csv", variables, time, names)
    out = tmp_path / "o.parquet"
    message = cli_error(["import", "crazyflie", str(log), "--scene", "ceiling", "--out", str(out)])
    assert "locSrv.qw" in message and "motion-capture pose" in message and "--rename" in message
    assert not out.exists()
    other = dict(variables, **{"mocap.qw": variables["locSrv.qw"]})
    log = write_csv(tmp_path / "mocap.csv", other, time, [*names, "mocap.qw"])
    assert (
        main(
            ["import", "crazyflie", str(log), "--scene", "ceiling", "--out", str(out), "--rename", "mocap.qw=locSrv.qw"]
        )
        == 0
    )
    assert len(read_dataset(out)) == len(time)
    session = tmp_path / "session"
    session.mkdir()
    write_csv(session / "sensors.csv", variables, time, SENSORS)
    write_csv(session / "pose.csv", {n: variables[n][:0] for n in MOCAP_VARIABLES}, time[:0], MOCAP_VARIABLES)
    empty = tmp_path / "e.parquet"
    message = cli_error(["import", "crazyflie", str(session), "--scene", "ceiling", "--out", str(empty)])
    assert "locSrv.x" in message and "no sample" in message  # a block that logged nothing
    assert "logs no variable 'mocap.q'" in cli_error(
        [
            "import",
            "crazyflie",
            str(log),
            "--scene",
            "ceiling",
            "--out",
            str(tmp_path / "x.parquet"),
            "--rename",
            "mocap.q=locSrv.qw",
        ]
    )


def test_a_gap_in_a_log_is_named(tmp_path, one_flight, cli_error):
    variables, time = one_flight
    sensors = write_csv(tmp_path / "sensors.csv", variables, time, SENSORS)
    keep = (time < time[40]) | (time > time[50])  # half a second of pose lost
    pose = {n: variables[n][keep] for n in MOCAP_VARIABLES}
    session = tmp_path / "session"
    session.mkdir()
    sensors.rename(session / "sensors.csv")
    write_csv(session / "pose.csv", pose, time[keep], MOCAP_VARIABLES)
    out = tmp_path / "o.parquet"
    message = cli_error(["import", "crazyflie", str(session), "--scene", "ceiling", "--out", str(out)])
    assert "locSrv." in message and "--max-gap" in message
    assert (
        main(
            [
                "import",
                "crazyflie",
                str(session),
                "--scene",
                "ceiling",
                "--out",
                str(tmp_path / "o.parquet"),
                "--max-gap",
                "1",
            ]
        )
        == 0
    )


@pytest.mark.parametrize(
    "content, says",
    [
        (b"", "is empty"),
        (b"\x00\x01garbage", "neither a Crazyflie uSD log"),
        (b"\xbc\x07\x00\x01\x00", "version 7"),
        (b"\xbc\x02\x00\x01\x00\xff\xff", "truncated inside its header"),
    ],
)
def test_what_is_not_a_log_is_refused(tmp_path, content, says, cli_error):
    log = tmp_path / "log00"
    log.write_bytes(content)
    message = cli_error(["import", "crazyflie", str(log), "--scene", "ceiling", "--out", str(tmp_path / "o.parquet")])
    assert says in message and str(log) in message


def test_bad_import_arguments(tmp_path, one_flight, cli_error):
    variables, time = one_flight
    log = write_csv(tmp_path / "f.csv", variables, time)
    base = ["import", "crazyflie", str(log), "--scene", "ceiling"]
    assert "does not exist" in cli_error(
        ["import", "crazyflie", str(tmp_path / "nope"), "--scene", "ceiling", "--out", str(tmp_path / "o.parquet")]
    )
    assert "OLD=NEW" in cli_error([*base, "--out", str(tmp_path / "o.parquet"), "--rename", "mocap.x"])
    assert "--pose-offset" in cli_error([*base, "--out", str(tmp_path / "o.parquet"), "--pose-offset", "1,2"])
    assert "procedural" in cli_error(
        ["import", "crazyflie", str(log), "--scene", "procedural", "--out", str(tmp_path / "o.parquet")]
    )
    room = tmp_path / "room.yaml"  # a user's scene with two surfaces: the flights' one must be said
    room.write_text(
        "vehicle: cf134\n"
        "arena: {low: [-2, -2, 0], high: [2, 2, 2.1]}\n"
        "start: {position: [0, 0, 1], yaw: 0}\n"
        "obstacles:\n"
        "  - {type: ground, height: 0.0}\n"
        "  - {type: wall, center: [1.5, 0], size: [0.003, 0.8], height: 2.0}\n"
        "  - {type: ceiling, center: [0, 0], height: 1.5, size: [0.6, 0.6]}\n"
    )
    message = cli_error(["import", "crazyflie", str(log), "--scene", str(room), "--out", str(tmp_path / "r.parquet")])
    assert "ceiling, wall" in message and "--surface" in message
    assert (
        main(
            [
                "import",
                "crazyflie",
                str(log),
                "--scene",
                str(room),
                "--surface",
                "ceiling",
                "--out",
                str(tmp_path / "r.parquet"),
            ]
        )
        == 0
    )
    assert read_dataset(tmp_path / "r.parquet").metadata["surface"] == "ceiling"
    out = tmp_path / "taken.parquet"
    out.write_bytes(b"mine")
    assert "--overwrite" in cli_error([*base, "--out", str(out)])
    assert out.read_bytes() == b"mine"
    # a folder is named as one (--overwrite was advised, which then refused the folder)
    assert "a folder is there, where a file is to be written" in cli_error([*base, "--out", str(tmp_path)])
    # a surface the scene lacks: every row's distance to it would be the ray cap
    assert "the scene has no wall obstacle" in cli_error([*base, "--surface", "wall", "--out", str(tmp_path / "w.pq")])
    assert not (tmp_path / "w.pq").exists()
    stopped = dict(variables, **{n: np.zeros(len(time)) for n in MOTOR_VARIABLES})
    log = write_csv(tmp_path / "ground.csv", stopped, time)
    assert "no flight" in cli_error(
        ["import", "crazyflie", str(log), "--scene", "ceiling", "--out", str(tmp_path / "g.parquet")]
    )
