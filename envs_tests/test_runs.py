"""Runs: interruption (SIGTERM, SIGINT, a killed parent), one output per run (locks), run identity.

The signal tests spawn the real ``ipe-gym`` command at a tiny size, signal its main process while its
workers fly, and check the exit code, that no worker survives and that a rerun resumes."""

import json
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ipe_gym.cli import main
from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.runs import OutputBusy, lock_path, output_lock, setting_differences

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")

# one hover trial of 300 s takes ~2.5 s on one core; 3 trials on 2 workers make jobs [0, 1] and [2].
# Either job may end first (on a loaded machine [0, 1] sometimes does), so the signal tests wait for
# the first job's trials and then check that those, and only those, were kept
JOBS = (["trial_00002.parquet"], ["trial_00000.parquet", "trial_00001.parquet"])
COLLECT = [
    "collect",
    "--trajectory",
    "hover",
    "--trials",
    "3",
    "--duration",
    "300",
    "--workers",
    "2",
    "--out",
    "h.parquet",
]


class _Run:
    """The CLI in a subprocess. Its output goes to files, not pipes: a surviving worker would hold a
    pipe open, and reading it would hang the test instead of failing it."""

    count = 0

    def __init__(self, args, cwd):
        _Run.count += 1
        self.log = Path(cwd) / f".cli_{_Run.count}.log"
        with open(self.log, "w") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "ipe_gym.cli", *args], cwd=cwd, stdout=log, stderr=subprocess.STDOUT
            )
        self.pid = self.process.pid

    def poll(self):
        return self.process.poll()

    def send_signal(self, signum):
        self.process.send_signal(signum)

    def kill(self):
        self.process.kill()

    def wait(self, timeout):
        return self.process.wait(timeout=timeout)

    @property
    def returncode(self):
        return self.process.returncode

    def output(self):
        return self.log.read_text()

    def finish(self, timeout):
        """Wait for the end; (return code, output)."""
        try:
            code = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            raise AssertionError(f"the command did not end within {timeout} s")
        return code, self.output()


def _spawn(args, cwd):
    return _Run(args, cwd)


def _children(pid):
    """Every live descendant of ``pid``."""
    try:
        import psutil

        return {c.pid for c in psutil.Process(pid).children(recursive=True)}
    except ImportError:  # /proc: a process's parent is field 4 of its stat line
        parents = {}
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                try:
                    parents[int(entry.name)] = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError, IndexError):
                    pass
        found, frontier = set(), {pid}
        while frontier:
            frontier = {p for p, parent in parents.items() if parent in frontier} - found
            found |= frontier
        return found


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead, only not yet reaped
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


class EndedFirst(AssertionError):
    """The watched command finished before the state a test waits for."""


def _wait_for(condition, timeout, what, process=None):
    end = time.monotonic() + timeout
    while not condition():
        if process is not None and process.poll() is not None:
            raise EndedFirst(f"the command ended (rc {process.returncode}) before {what}: {process.output()}")
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _signal_while_flying(process, ready, signum, timeout=60):
    """Send ``signum`` (or each of a tuple, back to back) once ``ready()``; return (return code,
    seconds to exit, workers seen, output)."""
    workers = set()

    def watch():
        workers.update(_children(process.pid))
        return ready()

    _wait_for(watch, timeout, "the run to get going", process)
    workers.update(_children(process.pid))
    sent = time.monotonic()
    for one in signum if isinstance(signum, tuple) else (signum,):
        process.send_signal(one)
    code, output = process.finish(20)
    return code, time.monotonic() - sent, workers, output


def _kept(parts):
    """The trial files a collection has written so far (its temporary files start with a dot)."""
    return sorted(p.name for p in parts.glob("trial_*"))


def _assert_no_survivor(workers):
    assert workers, "the run started no worker process"
    end = time.monotonic() + 5
    while any(_alive(w) for w in workers) and time.monotonic() < end:
        time.sleep(0.05)
    survivors = [w for w in workers if _alive(w)]
    for pid in survivors:  # a failing test must not leave them flying
        os.kill(pid, signal.SIGKILL)
    assert not survivors, "workers outlived the run"


# SIGINT then SIGTERM at once: measured before, both workers lived on, stuck on a pipe
@pytest.mark.parametrize(
    "signum, code", [(signal.SIGTERM, (143,)), (signal.SIGINT, (130,)), ((signal.SIGINT, signal.SIGTERM), (130, 143))]
)
def test_a_signalled_collection_ends_its_workers_and_resumes(tmp_path, signum, code):
    # the two jobs take about as long: when both finish between two polls there is no moment with
    # one job kept to signal in, and the collection is flown again in a fresh folder (CI met this once)
    for attempt in range(3):
        folder = tmp_path / f"attempt{attempt}"
        folder.mkdir()
        parts = folder / "h.parquet.parts"
        try:
            rc, seconds, workers, stderr = _signal_while_flying(
                _spawn(COLLECT, folder), lambda: _kept(parts) in JOBS, signum
            )
            break
        except EndedFirst:
            continue
    else:
        raise AssertionError("in three collections both jobs finished before one could be signalled")
    _assert_no_survivor(workers)
    assert rc in code, stderr
    assert "Traceback" not in stderr and "run the same command again to resume" in stderr
    assert seconds < 5
    kept = _kept(parts)
    assert kept in JOBS, kept  # one job's trials, whole: the other job was in flight and is not written
    assert not (folder / "h.parquet").exists() and not lock_path(folder / "h.parquet").exists()
    if signum != signal.SIGTERM:
        return  # one resume check is enough
    code, err = _spawn(COLLECT, folder).finish(120)
    assert code == 0, err
    # the progress bar starts at the kept trials: they are not flown again
    assert re.search(rf"\b{len(kept)}/3 \[00:00<\?", err), err
    data = read_dataset(folder / "h.parquet")
    assert sorted(set(data.columns["trial"].tolist())) == [0, 1, 2] and not parts.exists()


def test_workers_die_with_a_killed_parent(tmp_path):
    run = _spawn(COLLECT, tmp_path)
    workers = set()

    def flying():
        workers.update(_children(run.pid))
        return len(workers) >= 2

    _wait_for(flying, 60, "two workers", run)
    time.sleep(0.3)  # past the workers' start-up
    workers.update(_children(run.pid))
    run.kill()  # SIGKILL: no handler runs in the parent
    run.finish(10)
    _assert_no_survivor(workers)


ORPHAN = """
import os, sys, time
from ipe_gym.runs import die_with_parent
sys.platform = "darwin"  # no prctl: only the portable watch of the parent pid is left
parent = os.getpid()
child = os.fork()
if child == 0:
    die_with_parent(parent)
    time.sleep(60)
    os._exit(0)
print(child, flush=True)
time.sleep(60)
"""


def test_the_portable_parent_watch_ends_an_orphan():
    middle = subprocess.Popen([sys.executable, "-c", ORPHAN], stdout=subprocess.PIPE, text=True)
    child = int(middle.stdout.readline())
    assert _alive(child)
    middle.kill()
    middle.wait(timeout=10)
    _assert_no_survivor({child})


def test_a_signalled_benchmark_ends_its_workers_and_resumes(tmp_path):
    args = [
        "benchmark",
        "--task",
        "ground",
        "--policies",
        "pf-oracle",
        "--episodes",
        "12",
        "--workers",
        "2",
        "--out",
        "bench",
    ]
    parts = tmp_path / "bench" / "ground" / "episodes.parts"
    run = _spawn(args, tmp_path)
    rc, seconds, workers, stderr = _signal_while_flying(
        run, lambda: len(list(parts.glob("*.npz"))) >= 3, signal.SIGTERM
    )
    _assert_no_survivor(workers)
    assert rc == 143 and "Traceback" not in stderr, stderr
    kept = len(list(parts.glob("*.npz")))
    assert 3 <= kept < 24  # 12 episodes, each also flown without the obstacles
    code, err = _spawn(args, tmp_path).finish(120)
    assert code == 0, err
    assert re.search(rf"\b{kept}/24 \[00:00<\?", err), err  # the stored episodes are not flown again
    rows = (tmp_path / "bench" / "ground" / "episodes.csv").read_text().splitlines()
    assert len(rows) == 13 and not parts.exists()


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    folder = tmp_path_factory.mktemp("runs")
    return collect(
        "IPECeiling-v0",
        folder / "c.parquet",
        trials=3,
        duration=20.0,
        seed=1,
        workers=1,
        progress=False,
        trajectory_params={"period": 20.0, "near": 1.5, "far": 6.3},
    )


def test_a_terminated_training_keeps_finished_configurations(tmp_path, tiny_dataset):
    # epochs chosen so that one configuration trains for a few seconds
    args = [
        "train",
        "--data",
        str(tiny_dataset),
        "--configs",
        "I1,I2",
        "--networks",
        "4",
        "--epochs",
        "50",
        "--obstacle",
        "ceiling",
        "--out",
        "run",
    ]
    first, scores = tmp_path / "run" / "I1.pt", tmp_path / "run" / "I1.npz"
    run = _spawn(args, tmp_path)
    # a configuration is finished once both files are written (the checkpoint comes first)
    _wait_for(lambda: first.exists() and scores.exists(), 120, "the first configuration", run)
    run.send_signal(signal.SIGTERM)
    code, output = run.finish(20)
    assert code == 143 and "Traceback" not in output, output
    assert not (tmp_path / "run" / "I2.pt").exists()
    stamp = first.stat().st_mtime_ns
    code, err = _spawn(args, tmp_path).finish(180)
    assert code == 0, err
    assert first.stat().st_mtime_ns == stamp  # I1 was not trained again
    assert {row.split(",")[0] for row in (tmp_path / "run" / "accuracy.csv").read_text().splitlines()[1:]} == {
        "I1",
        "I2",
    }


def test_a_terminated_models_run_ends_its_workers(tmp_path):
    args = [
        "models",
        "--out",
        "models",
        "--obstacles",
        "ground",
        "--trials",
        "4",
        "--duration",
        "200",
        "--networks",
        "2",
        "--epochs",
        "1",
        "--workers",
        "2",
    ]
    run = _spawn(args, tmp_path)
    data_parts = tmp_path / "models" / "ground" / "data.parquet.parts"
    # the baseline flights run first; signal while the training flights are in the air
    rc, _, workers, stderr = _signal_while_flying(
        run, lambda: data_parts.exists() and len(_children(run.pid)) >= 2, signal.SIGTERM
    )
    _assert_no_survivor(workers)
    assert rc == 143 and "Traceback" not in stderr, stderr
    assert (tmp_path / "models" / "ground" / "baseline.json").exists()  # finished work is kept


# ---- one output, one run ---------------------------------------------------------------------------


def test_a_second_run_on_a_busy_output_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first = _spawn(COLLECT, tmp_path)
    _wait_for(lock_path(tmp_path / "h.parquet").exists, 60, "the lock", first)
    try:
        assert main(COLLECT) == 2
        message = capsys.readouterr().err
        assert message.startswith("ipe-gym: error:") and "being written by another ipe-gym run" in message
        assert f"pid {first.pid}" in message
    finally:
        first.send_signal(signal.SIGTERM)
        first.finish(20)
    assert not lock_path(tmp_path / "h.parquet").exists()  # released on exit


def test_a_lock_left_by_a_dead_run_is_taken(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "d.parquet"
    lock_path(out).write_text(json.dumps({"pid": dead.pid, "command": "ipe-gym collect"}))
    collect("IPECeiling-v0", out, trajectory="hover", trials=1, duration=1.0, workers=1, progress=False)
    assert out.exists() and not lock_path(out).exists()


def _try_lock(path, answer):
    try:
        with output_lock(path):
            answer.put("locked")
    except OutputBusy as exc:
        answer.put(str(exc))


def test_the_lock_excludes_other_processes_and_nests_in_one(tmp_path):
    out = tmp_path / "run"
    context = multiprocessing.get_context("spawn")  # a process that inherits nothing of ours
    with output_lock(out):
        with output_lock(out):  # a command calling another on the same output
            pass
        answer = context.Queue()
        other = context.Process(target=_try_lock, args=(out, answer))
        other.start()
        other.join(30)
        assert f"pid {os.getpid()}" in answer.get(timeout=5)
    other = context.Process(target=_try_lock, args=(out, answer))
    other.start()
    other.join(30)
    assert answer.get(timeout=5) == "locked"


# ---- run identity ----------------------------------------------------------------------------------


def test_collect_refuses_to_replace_another_finished_dataset(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = [
        "collect",
        "--trajectory",
        "hover",
        "--trials",
        "1",
        "--duration",
        "2",
        "--workers",
        "1",
        "--out",
        "d.parquet",
    ]
    assert main(args) == 0
    stamp = (tmp_path / "d.parquet").stat().st_mtime_ns
    # the same collection, its path spelled another way: kept as it is, and said so
    capsys.readouterr()
    assert main([*args[:-1], str(tmp_path / "d.parquet")]) == 0
    assert (tmp_path / "d.parquet").stat().st_mtime_ns == stamp
    assert capsys.readouterr().out.strip().endswith(f"kept {tmp_path / 'd.parquet'}")
    capsys.readouterr()
    other = [a if a != "2" else "3" for a in args]
    assert main(other) == 2
    message = capsys.readouterr().err
    assert "duration: 2.0 -> 3.0" in message and "--overwrite" in message
    assert read_dataset(tmp_path / "d.parquet").metadata["duration"] == 2.0
    assert main([*other, "--overwrite"]) == 0
    assert read_dataset(tmp_path / "d.parquet").metadata["duration"] == 3.0


def test_unfinished_trials_of_another_collection_name_the_difference(tmp_path):
    small = dict(trajectory="hover", trials=2, duration=1.0, workers=1, progress=False)
    other = read_dataset(collect("IPECeiling-v0", tmp_path / "other.parquet", seed=9, **small)).metadata
    parts = tmp_path / "d.parquet.parts"
    parts.mkdir()
    spec = {
        k: other[k]
        for k in (
            "env_id",
            "scene",
            "config",
            "trajectory",
            "trajectory_params",
            "surface",
            "duration",
            "seed",
            "trials",
            "package_version",
        )
    }
    (parts / "manifest.json").write_text(json.dumps({"fingerprint": "other", "spec": spec}))
    with pytest.raises(ValueError, match=r"different collection \(seed: 9 -> 0\)"):
        collect("IPECeiling-v0", tmp_path / "d.parquet", **small)
    collect("IPECeiling-v0", tmp_path / "d.parquet", overwrite=True, **small)
    assert read_dataset(tmp_path / "d.parquet").metadata["seed"] == 0


def test_a_training_run_is_one_run_however_its_paths_are_spelled(tmp_path, tiny_dataset, monkeypatch):
    import ipe_gym.learning.sweep as sweep_module
    from ipe_gym.learning.ensemble import TrainSettings

    settings = TrainSettings(epochs=1)
    monkeypatch.chdir(tiny_dataset.parent)
    sweep_module.train_sweep(tiny_dataset.name, ["I1"], tmp_path / "run", networks=2, settings=settings, progress=False)
    trained = []
    real = sweep_module.train_ensemble
    monkeypatch.setattr(sweep_module, "train_ensemble", lambda *a, **k: (trained.append(1), real(*a, **k))[1])
    # absolute data path: the same data (its hash), the same run
    sweep_module.train_sweep(
        tiny_dataset.resolve(), ["I1"], tmp_path / "run", networks=2, settings=settings, progress=False
    )
    assert trained == []
    with pytest.raises(ValueError, match=r"other settings or data \(networks: 2 -> 3\)"):
        sweep_module.train_sweep(tiny_dataset, ["I1"], tmp_path / "run", networks=3, settings=settings, progress=False)


def test_setting_differences_name_nested_keys():
    assert setting_differences({"a": 1, "c": {"d": 2, "e": 3}}, {"a": 1, "c": {"d": 5, "e": 3}, "f": 0}) == [
        "c.d: 2 -> 5",
        "f: (not set) -> 0",
    ]


def test_a_models_folder_named_relative_then_absolute_is_one_run(tmp_path, monkeypatch):
    # the case: 'demo --out outputs/demo', then '--out $PWD/outputs/demo', was refused as "other settings"
    import ipe_gym.learning.sweep as sweep_module
    from ipe_gym.avoidance.models import train_models

    size = dict(obstacles=["ground"], trials=2, duration=10.0, networks=2, epochs=1, workers=1, progress=False)
    monkeypatch.chdir(tmp_path)
    train_models("models", **size)
    trained = []
    monkeypatch.setattr(sweep_module, "train_ensemble", lambda *a, **k: trained.append(1))
    runs = train_models(tmp_path / "models", **size)
    assert trained == [] and (runs["ground"] / "accuracy.csv").exists()
