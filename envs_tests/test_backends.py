"""The Ray backend (``--backend ray``): the same units as the local pool, byte-identical files, resumable.

One local Ray instance of 2 CPUs serves the module (``ray.init(num_cpus=2)``, as CI runs it); each
test compares what Ray wrote with what the local backend wrote for the same arguments."""

import hashlib
import sys

import pytest

import ipe_gym.data.collection as collect_module
from ipe_gym.avoidance.benchmark import benchmark
from ipe_gym.backends import current_backend, default_workers, run_units, use_backend
from ipe_gym.cli import main
from ipe_gym.data import collect
from ipe_gym.data.trajectories import make_trajectory
from ipe_gym.learning.ensemble import TrainSettings
from ipe_gym.learning.sweep import train_sweep

ray = pytest.importorskip("ray")

SMALL = dict(
    trials=4, duration=3.0, seed=11, progress=False, trajectory_params={"period": 3.0, "near": 2.0, "far": 6.0}
)


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def local_collection(tmp_path_factory):
    path = tmp_path_factory.mktemp("local") / "ceiling.parquet"
    return collect("IPECeiling-v0", path, workers=2, **SMALL)


def test_a_ray_collection_is_byte_identical_to_the_local_one(cluster, local_collection, tmp_path):
    with use_backend("ray"):
        assert current_backend().kind == "ray" and default_workers() == 2  # the cluster's CPUs
        remote = collect("IPECeiling-v0", tmp_path / "ceiling.parquet", workers=2, **SMALL)
    assert current_backend().kind == "local"
    assert _sha(remote) == _sha(local_collection)
    assert ray.is_initialized()  # a connection the block did not make is left open


def test_an_interrupted_ray_collection_resumes_without_flying_finished_trials(
    cluster, local_collection, tmp_path, monkeypatch
):
    out = tmp_path / "resumed.parquet"
    monkeypatch.setattr(collect_module, "MAX_VEHICLES_PER_ENV", 1)  # one trial per unit
    real_write, written = collect_module.write_table, []

    def interrupted_write(table, path):
        written.append(path.name)
        real_write(table, path)
        if len(written) == 1:
            raise KeyboardInterrupt  # Ctrl-C after the first finished trial

    monkeypatch.setattr(collect_module, "write_table", interrupted_write)
    with use_backend("ray"), pytest.raises(KeyboardInterrupt):
        collect("IPECeiling-v0", out, workers=2, **SMALL)
    assert not out.exists() and len(list((tmp_path / "resumed.parquet.parts").glob("trial_*.parquet"))) == 1
    monkeypatch.setattr(collect_module, "write_table", real_write)
    submitted = []
    real_run = collect_module.run_units

    def recorded_run(fn, jobs, workers, on_result):
        submitted.extend(trial for job in jobs for trial in job["trials"])
        real_run(fn, jobs, workers, on_result)

    monkeypatch.setattr(collect_module, "run_units", recorded_run)
    with use_backend("ray"):
        collect("IPECeiling-v0", out, workers=2, **SMALL)
    finished = int(written[0].removeprefix("trial_").removesuffix(".parquet"))
    assert sorted(submitted) == [t for t in range(4) if t != finished]
    assert _sha(out) == _sha(local_collection)


def test_a_ray_benchmark_writes_the_local_episodes(cluster, tmp_path):
    benchmark("ground", ["none", "pf-oracle"], 1, tmp_path / "local", seed=2, workers=2, progress=False)
    with use_backend("ray"):
        benchmark("ground", ["none", "pf-oracle"], 1, tmp_path / "ray", seed=2, workers=2, progress=False)
    for name in ("episodes.csv", "summary.csv", "summary.json"):
        assert (tmp_path / "ray" / "ground" / name).read_bytes() == (tmp_path / "local" / "ground" / name).read_bytes()


def test_a_ray_training_run_trains_each_configuration_on_a_worker_with_the_local_bytes(
    cluster, local_collection, tmp_path
):
    settings = TrainSettings(epochs=1, batch_size=64)
    local = train_sweep(
        local_collection, ["I1", "I2"], tmp_path / "local", networks=3, settings=settings, progress=False
    )
    with use_backend("ray"):
        remote = train_sweep(
            local_collection, ["I1", "I2"], tmp_path / "ray", networks=3, settings=settings, progress=False
        )
    for name in ("I1.pt", "I1.npz", "I2.pt", "I2.npz", "accuracy.csv"):
        assert (remote / name).read_bytes() == (local / name).read_bytes(), name


def test_a_user_mistake_in_a_ray_unit_raises_its_own_type(cluster):
    # the unit raises ValueError inside a Ray actor; the parent sees the ValueError, not Ray's wrapper
    with use_backend("ray"), pytest.raises(ValueError, match="nope"):
        run_units(make_trajectory, ["nope"], 2, lambda index, result: None)


def test_the_cli_runs_a_collection_on_ray_and_refuses_an_address_without_it(
    cluster, local_collection, tmp_path, capsys
):
    out = tmp_path / "cli.parquet"
    code = main(
        [
            "collect",
            "--env",
            "IPECeiling-v0",
            "--trials",
            "4",
            "--duration",
            "3",
            "--seed",
            "11",
            "--params",
            '{"period": 3.0, "near": 2.0, "far": 6.0}',
            "--workers",
            "2",
            "--backend",
            "ray",
            "--out",
            str(out),
        ]
    )
    assert code == 0 and _sha(out) == _sha(local_collection)
    code = main(["collect", "--trials", "1", "--address", "127.0.0.1:6379", "--out", str(tmp_path / "x.parquet")])
    assert code == 2 and "needs --backend ray" in capsys.readouterr().err
    assert not (tmp_path / "x.parquet").exists()


def test_without_ray_installed_the_backend_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails, as without the extra
    code = main(["collect", "--trials", "1", "--backend", "ray", "--out", str(tmp_path / "x.parquet")])
    assert code == 2 and 'pip install "ipe-gym[ray]"' in capsys.readouterr().err
