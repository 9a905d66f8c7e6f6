"""Every user mistake is one ``ipe-gym: error:`` line and exit code 2, never a traceback."""

import shutil

import pyarrow.parquet as pq
import pytest

from ipe_gym.cli import main
from ipe_gym.data.collection import collect
from ipe_gym.learning.ensemble import Ensemble, TrainSettings
from ipe_gym.learning.sweep import read_scores, train_sweep

TRAIN = ["--configs", "I1", "--networks", "2", "--epochs", "1", "--obstacle", "ceiling"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny dataset and a run trained on it by the CLI."""
    folder = tmp_path_factory.mktemp("cli")
    data = collect(
        "IPECeiling-v0",
        folder / "c.parquet",
        trials=3,
        duration=10.0,
        seed=1,
        workers=1,
        progress=False,
        trajectory_params={"period": 10.0, "near": 2.0, "far": 6.3},
    )
    assert main(["train", "--data", str(data), *TRAIN, "--out", str(folder / "run")]) == 0
    return data, folder / "run"


def test_evaluate_names_a_file_given_for_the_run_and_prints_nothing_before_a_missing_trace(
    tmp_path, trained, capsys, cli_error
):
    data, run = trained
    assert f"{data} is a file, not a run folder" in cli_error(["evaluate", str(data)])
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    for trace in copy.glob("I*.npz"):
        trace.unlink()
    capsys.readouterr()
    assert main(["evaluate", str(copy)]) == 2
    printed = capsys.readouterr()
    assert printed.out == "" and ".npz" in printed.err  # the table came before the error


def test_training_on_a_surface_the_flights_never_reach_is_refused(tmp_path, trained, cli_error):
    """A ceiling dataset's ground distance is the ray cap on every row: eq. (11) scored 100 % there."""
    data, _ = trained
    message = cli_error(["train", "--data", str(data), *TRAIN, "--obstacle", "ground", "--out", str(tmp_path / "r")])
    assert f"dataset {data} never comes within the ray cap d_max = 0.5 m of the ground" in message
    assert "(its flights follow the ceiling: --obstacle ceiling?)" in message
    assert not (tmp_path / "r").exists()


def test_a_dataset_missing_a_column_is_refused_before_training(tmp_path, trained, capsys, cli_error):
    data, _ = trained
    table = pq.read_table(data)
    bad = tmp_path / "no_motor_1.parquet"
    pq.write_table(table.drop_columns(["motor_1"]), bad)  # the schema metadata stay: an ipe-gym dataset
    message = cli_error(["train", "--data", str(bad), *TRAIN, "--out", str(tmp_path / "run")])
    assert "motor_1" in message and str(bad) in message
    assert not (tmp_path / "run").exists()  # refused before anything was written


@pytest.mark.parametrize(
    "option, value, says",
    [
        ("--obstacle", "floor", "invalid choice: 'floor'"),
        ("--networks", "0", "must be >= 1"),
        ("--epochs", "0", "must be >= 1"),
        ("--window", "-3", "must be >= 1"),
        ("--batch-size", "0", "must be >= 1"),
        ("--engine", "cuda", "must be one of fused, torch"),
    ],
)
def test_bad_training_arguments(tmp_path, trained, capsys, option, value, says, cli_error):
    data, _ = trained
    argv = ["train", "--data", str(data), *TRAIN, option, value, "--out", str(tmp_path / "run")]
    message = cli_error(argv)
    assert option in message and says in message
    assert not (tmp_path / "run").exists()


def test_the_library_refuses_what_the_cli_refuses(tmp_path, trained):
    data, _ = trained
    with pytest.raises(ValueError, match="obstacle must be one of"):
        train_sweep(data, ["I1"], tmp_path / "run", networks=2, obstacle="floor", progress=False)
    with pytest.raises(ValueError, match="networks must be"):
        train_sweep(data, ["I1"], tmp_path / "run", networks=0, progress=False)
    with pytest.raises(ValueError, match="epochs must be >= 1"):  # would save untrained networks
        train_sweep(data, ["I1"], tmp_path / "run", networks=2, settings=TrainSettings(epochs=0), progress=False)
    with pytest.raises(ValueError, match="needs a baseline"):  # before I1 trains, not after
        train_sweep(data, ["I1", "I4"], tmp_path / "run", networks=2, progress=False)
    assert not (tmp_path / "run").exists()


def _copy(run, tmp_path):
    return shutil.copytree(run, tmp_path / "run")


def _truncate(path):
    content = path.read_bytes()
    path.write_bytes(content[: len(content) // 2])


def test_a_truncated_npz_is_named(tmp_path, trained, capsys, cli_error):
    run = _copy(trained[1], tmp_path)
    _truncate(run / "I1.npz")
    message = cli_error(["evaluate", str(run)])
    assert str(run / "I1.npz") in message and "corrupt" in message
    message = cli_error(["train", "--data", str(trained[0]), *TRAIN, "--out", str(run)])
    assert str(run / "I1.npz") in message


def test_a_truncated_checkpoint_is_named(tmp_path, trained, capsys, cli_error):
    run = _copy(trained[1], tmp_path)
    _truncate(run / "I1.pt")
    message = cli_error(["train", "--data", str(trained[0]), *TRAIN, "--out", str(run)])
    assert str(run / "I1.pt") in message and "corrupt" in message
    with pytest.raises(ValueError, match="checkpoint .*I1.pt is corrupt"):
        Ensemble.load(run / "I1.pt")


@pytest.mark.parametrize(
    "garbage", ["\x00\x01garbage", "config,network,seed,accuracy\nI1,0,1,not-a-number\n", "nothing,here\n1,2\n", ""]
)
def test_a_garbage_accuracy_table_is_named(tmp_path, trained, capsys, garbage, cli_error):
    run = _copy(trained[1], tmp_path)
    (run / "accuracy.csv").write_text(garbage)
    message = cli_error(["evaluate", str(run)])
    assert str(run / "accuracy.csv") in message
    with pytest.raises(ValueError, match="accuracy.csv"):
        read_scores(run)


@pytest.mark.parametrize("content", ["{not json", '{"accuracy": 0.8}'])
def test_a_corrupt_constant_predictor_is_named(tmp_path, trained, capsys, content, cli_error):
    run = _copy(trained[1], tmp_path)
    (run / "constant.json").write_text(content)
    message = cli_error(["evaluate", str(run)])
    assert str(run / "constant.json") in message and "corrupt" in message


@pytest.mark.parametrize("content", ["{not json", "[1, 2]"])
def test_a_corrupt_run_json_is_named(tmp_path, trained, capsys, content, cli_error):
    run = _copy(trained[1], tmp_path)
    (run / "run.json").write_text(content)
    message = cli_error(["train", "--data", str(trained[0]), *TRAIN, "--out", str(run)])
    assert str(run / "run.json") in message and "corrupt" in message


def test_a_corrupt_collection_manifest_is_named(tmp_path, capsys, cli_error):
    parts = tmp_path / "d.parquet.parts"
    parts.mkdir()
    (parts / "manifest.json").write_text('{"fingerprint": ')
    message = cli_error(
        ["collect", "--trials", "1", "--duration", "1", "--workers", "1", "--out", str(tmp_path / "d.parquet")]
    )
    assert str(parts / "manifest.json") in message


def test_a_truncated_dataset_is_named(tmp_path, trained, capsys, cli_error):
    bad = tmp_path / "cut.parquet"
    shutil.copy(trained[0], bad)
    _truncate(bad)
    message = cli_error(["train", "--data", str(bad), *TRAIN, "--out", str(tmp_path / "run")])
    assert str(bad) in message and "not an ipe-gym dataset" in message


def test_an_unknown_env_is_named(tmp_path, capsys, cli_error):
    message = cli_error(["render", "--env", "Nope-v0", "--out", str(tmp_path / "f.png")])
    assert "unknown env id 'Nope-v0'" in message and "IPECourse-v0" in message


@pytest.mark.parametrize(
    "argv, says",
    [
        (["collect", "--trials", "0", "--out", "x.parquet"], "--trials: must be >= 1"),
        (["collect", "--duration", "-1", "--out", "x.parquet"], "--duration: must be a finite number > 0"),
        (["collect", "--params", "{near: 1}", "--out", "x.parquet"], "--params must be JSON"),
        (["benchmark", "--episodes", "0"], "--episodes: must be >= 1"),
        (["demo", "--duration", "2", "--out", "d"], "the ceiling flight (--duration) needs 15 s to reach both ends"),
        (["benchmark", "--workers", "0"], "--workers: must be >= 1"),
        (["calibrate", "--ratios", "1.2,two"], "--ratios must be a comma list"),
        (["calibrate", "--ratios", "1.2,1.20"], "--ratios gives a value twice"),  # a doubled row
        (["benchmark", "--task", "ground,ground"], "--task names ground twice"),  # flown twice
        (["train", "--data", "d.parquet", "--configs", "I1,I4,I1", "--out", "r"], "--configs names I1 twice"),
        (["models", "--out", "m", "--networks", "0"], "--networks: must be >= 1"),
        (["models", "--out", "m", "--temporal-approaches", "1"], "--temporal-approaches: must be 0 or >= 2"),
        (["models", "--out", "m", "--temporal-features", "1"], "--temporal-features: must be 0 or >= 2"),
        (["models", "--out", "m", "--temporal-stiffness", "-1"], "--temporal-stiffness: must be"),
        (["models", "--out", "m", "--temporal-seed", "-1"], "--temporal-seed: must be >= 0"),
        (["models", "--out", "m", "--temporal-dither", "0.02"], "--temporal-dither: must be at most 0.015"),
        (["models", "--out", "m", "--temporal-dither", "-0.01"], "--temporal-dither: must be a finite number >= 0"),
        (["models", "--out", "m", "--temporal-dithered-sinusoids", "--temporal-dither", "0"], "need a dither > 0"),
    ],
)
def test_bad_arguments_are_one_line(tmp_path, capsys, monkeypatch, argv, says, cli_error):
    monkeypatch.chdir(tmp_path)
    assert says in cli_error(argv)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models") / "models"
    assert (
        main(
            [
                "models",
                "--out",
                str(folder),
                "--obstacles",
                "ground",
                "--trials",
                "2",
                "--duration",
                "10",
                "--networks",
                "2",
                "--epochs",
                "1",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    return folder


@pytest.mark.parametrize("policy, damaged", [("pf-dnn", "run.json"), ("pf-power", "power_model.json")])
def test_a_corrupt_file_of_a_models_folder_is_named(tmp_path, models, capsys, policy, damaged, cli_error):
    copy = shutil.copytree(models, tmp_path / "models")
    (copy / "ground" / "run" / damaged).write_text("{broken")
    message = cli_error(
        [
            "benchmark",
            "--task",
            "ground",
            "--policies",
            policy,
            "--episodes",
            "1",
            "--workers",
            "1",
            "--models",
            str(copy),
            "--out",
            str(tmp_path / "bench"),
        ]
    )
    assert str(copy / "ground" / "run" / damaged) in message


# ---- mistakes found by trying them one by one (each used to end in a traceback, a silent wrong
# answer or a file left behind) ------------------------------------------------------------------


def test_an_output_folder_that_is_a_file_is_named(tmp_path, cli_error):
    taken = tmp_path / "taken.txt"
    taken.write_text("mine")
    message = cli_error(
        ["benchmark", "--task", "ceiling", "--policies", "none", "--episodes", "1", "--out", str(taken)]
    )
    assert f"{taken} exists and is not a folder" in message
    assert taken.read_text() == "mine"


def test_an_unwritable_output_is_named_before_its_lock(tmp_path, cli_error):
    argv = ["collect", "--env", "IPECeiling-v0", "--trials", "1", "--duration", "1", "--workers", "1"]
    message = cli_error([*argv, "--out", "/proc/ipe-gym-test.parquet"])
    assert message.startswith("ipe-gym: error: /proc/ipe-gym-test.parquet: ")  # checked before the lock
    # a command whose first write is its output's lock names the output, then the lock
    models = ["models", "--obstacles", "ceiling", "--no-temporal", "--trials", "2", "--duration", "1"]
    message = cli_error([*models, "--workers", "1", "--out", "/proc/ipe-gym-test"])
    assert message.startswith("ipe-gym: error: /proc/ipe-gym-test: ")
    assert "(its lock file /proc/.ipe-gym-test.lock)" in message
    assert "a folder is there, where a file is to be written" in cli_error(
        [*argv, "--out", str(tmp_path)]
    )  # refused before it flies


def test_baseline_checks_the_env_the_filter_and_the_output_before_flying(tmp_path, cli_error, monkeypatch):
    import ipe_gym.data.collection as collection

    def no_flight(*args, **kwargs):
        raise AssertionError("flew before the check")

    monkeypatch.setattr(collection, "collect", no_flight)
    argv = ["baseline", "--trials", "1", "--duration", "1", "--workers", "1"]
    assert "unknown env id 'Nope-v0'" in cli_error([*argv, "--env", "Nope-v0", "--out", str(tmp_path / "b.json")])
    assert "Nyquist" in cli_error([*argv, "--lowpass", "1000", "--out", str(tmp_path / "b.json")])
    assert "/proc/b.json" in cli_error([*argv, "--out", "/proc/b.json"])
    assert f"{tmp_path}: a folder is there" in cli_error([*argv, "--out", str(tmp_path)])


def test_a_baseline_of_the_same_flights_is_kept_and_one_of_others_refused(tmp_path, cli_error, capsys, monkeypatch):
    """Like a dataset: the same flights again keep the file without a flight, other flights are
    refused unless --overwrite, and the refusal names what differs."""
    import ipe_gym.data.collection as collection
    from ipe_gym.cli import main
    from ipe_gym.features.baseline import GaussianBaseline

    out = tmp_path / "b.json"
    argv = [
        "baseline",
        "--env",
        "IPEGround-v0",
        "--trials",
        "2",
        "--duration",
        "1",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out}")
    first = out.read_bytes()
    flown = collection.collect
    monkeypatch.setattr(collection, "collect", lambda *a, **k: pytest.fail("flew a baseline it had"))
    assert main(argv) == 0
    assert capsys.readouterr().out.startswith(f"kept {out}") and out.read_bytes() == first
    message = cli_error([*argv, "--seed", "3"])
    assert f"{out} holds a baseline fitted on other flights (seed: 0 -> 3;" in message
    assert message.endswith("use another --out, or pass --overwrite to replace it")
    assert out.read_bytes() == first
    assert "lowpass_hz: null -> 2.0" in cli_error([*argv, "--lowpass", "2"])
    monkeypatch.setattr(collection, "collect", flown)
    assert main([*argv, "--seed", "3", "--overwrite"]) == 0
    assert GaussianBaseline.load(out).provenance["seed"] == 3
    out.write_text("[1, 2]")
    assert "is not an ipe-gym baseline" in cli_error(argv)


def test_reproduce_at_another_size_in_the_same_folder_is_refused_before_it_writes(tmp_path, cli_error):
    """The quick reproduction's files stay its own: the medium size's baseline flights differ, and
    its refusal comes before any file is written (the baseline was flown again over the quick one's
    before), without an --overwrite the command does not have."""
    from ipe_gym.cli import main

    out = tmp_path / "r"
    assert main(["reproduce", "ground", "--quick", "--out", str(out), "--workers", "1"]) == 0
    files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    message = cli_error(["reproduce", "ground", "--size", "medium", "--out", str(out), "--workers", "1"])
    assert "holds a baseline fitted on other flights (duration: 10.0 -> 60.0;" in message
    assert "--overwrite" not in message
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == files


@pytest.mark.parametrize(
    "content, says",
    [("[1, 2]", "is not an ipe-gym baseline file"), ('{"format": "ipe-gym baseline 1"}', "damaged"), ("x", "not JSON")],
)
def test_a_baseline_file_that_is_not_one_is_named(tmp_path, trained, content, says, cli_error):
    data, _ = trained
    baseline = tmp_path / "b.json"
    baseline.write_text(content)
    message = cli_error(
        ["train", "--data", str(data), *TRAIN, "--baseline", str(baseline), "--out", str(tmp_path / "r")]
    )
    assert str(baseline) in message and says in message


@pytest.mark.parametrize(
    "extra, says",
    [
        (["--config", "NEG"], "nuisance.air.gust_std"),
        (["--channels", "nope"], "observations.channels[0]"),
        (["--surface", "nope"], "surface must be one of"),
        (["--params", '{"near": 0}'], "near must be > 0 (d/R)"),
        (["--split", "test"], "--split applies with --pilot"),
        (["--duration", "0.01"], "duration must be at least one control step (0.05 s), got 0.01"),  # 0 rows a trial
    ],
)
def test_collect_refuses_a_bad_setting_before_writing_anything(tmp_path, extra, says, cli_error):
    negative = tmp_path / "neg.yaml"
    negative.write_text("nuisance:\n  air: {gust_std: -1}\n")
    extra = [str(negative) if value == "NEG" else value for value in extra]
    out = tmp_path / "data" / "c.parquet"
    argv = ["collect", "--env", "IPECeiling-v0", "--trials", "1", "--duration", "1", "--workers", "1"]
    message = cli_error([*argv, *extra, "--out", str(out)])
    assert says in message
    assert not out.parent.exists() or not any(out.parent.iterdir())  # no parts folder, no manifest


def test_models_asks_for_two_trials_before_flying(tmp_path, cli_error):
    message = cli_error(
        ["models", "--obstacles", "ceiling", "--no-temporal", "--trials", "1", "--out", str(tmp_path / "m")]
    )
    assert "--trials" in message and "must be >= 2" in message
    assert not (tmp_path / "m").exists()


def test_models_refuses_the_dnns_flights_of_another_trials_in_the_same_folder(tmp_path, cli_error):
    """A --trials change reused the DNNs' dataset of the earlier run before, silently."""
    from ipe_gym.cli import main

    out = tmp_path / "m"
    argv = ["models", "--obstacles", "ceiling", "--no-temporal", "--duration", "2", "--networks", "1"]
    argv += ["--epochs", "1", "--workers", "1", "--out", str(out)]
    assert main([*argv, "--trials", "2"]) == 0
    files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    message = cli_error([*argv, "--trials", "3"])
    assert f"{out / 'ceiling' / 'data.parquet'} holds a finished dataset of a different collection" in message
    assert "trials: 2 -> 3" in message and "--overwrite" not in message
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == files


def test_reproduce_refuses_quick_with_another_size(tmp_path, cli_error):
    message = cli_error(["reproduce", "ceiling", "--quick", "--size", "full", "--out", str(tmp_path / "r")])
    assert "contradict" in message
    assert not (tmp_path / "r").exists()


def test_benchmark_refuses_an_empty_task_or_policy_list(tmp_path, cli_error):
    assert "--task names no task" in cli_error(["benchmark", "--task", "", "--out", str(tmp_path / "b")])
    assert "--policies names no policy" in cli_error(["benchmark", "--policies", ",", "--out", str(tmp_path / "b")])


def test_evaluate_writes_no_figure_when_a_run_file_is_missing(trained, tmp_path, cli_error):
    _, run = trained
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    for figure in copy.glob("*.png"):
        figure.unlink()
    (copy / "I1.npz").unlink()
    message = cli_error(["evaluate", str(copy)])
    assert "I1.npz is missing" in message
    assert not list(copy.glob("*.png"))


def test_plot_writes_the_file_it_names(trained, tmp_path, capsys, cli_error):
    data, _ = trained
    assert main(["plot", "dataset", str(data), "--out", str(tmp_path / "figure")]) == 0
    assert (tmp_path / "figure.png").is_file()
    assert f"wrote {tmp_path / 'figure.png'}" in capsys.readouterr().out
    assert "a folder is there, where a file is to be written" in cli_error(
        ["plot", "dataset", str(data), "--out", str(tmp_path)]
    )
    # a dataset recorded without the motors (--channels acc) was a KeyError traceback
    table = pq.read_table(data)
    acc_only = tmp_path / "acc.parquet"
    pq.write_table(table.drop_columns([n for n in table.column_names if n.startswith("motor_")]), acc_only)
    message = cli_error(["plot", "dataset", str(acc_only), "--out", str(tmp_path / "a.png")])
    assert f"{acc_only} has no motor command columns (motor_1, ...)" in message
    far = tmp_path / "far.parquet"  # a dataset that never comes near a surface names its nearest distance
    pq.write_table(table.slice(0, 5), far)
    assert "fewer than 10 samples within d_max = 0.5 m of any surface" in cli_error(
        ["plot", "dataset", str(far), "--out", str(tmp_path / "f.png")]
    )


def test_render_checks_its_file_name_before_rendering(tmp_path, cli_error):
    assert "a folder is there, where a file is to be written" in cli_error(
        ["render", "--env", "IPECeiling-v0", "--out", str(tmp_path)]
    )
    assert "image file name" in cli_error(["render", "--env", "IPECeiling-v0", "--out", str(tmp_path / "frame")])
    assert "Pillow writes" in cli_error(["render", "--env", "IPECeiling-v0", "--out", str(tmp_path / "frame.psd")])
    # the error for an unknown camera offers the free camera: the command can choose it
    assert "(or None for the free camera" in cli_error(["render", "--camera", "nope", "--out", str(tmp_path / "f.png")])
    for free in ("free", "None"):
        assert (
            main(["render", "--camera", free, "--width", "32", "--height", "24", "--out", str(tmp_path / "f.png")]) == 0
        )
        assert (tmp_path / "f.png").stat().st_size > 0


def test_a_folder_given_for_a_file_is_called_a_folder(tmp_path, cli_error):
    message = cli_error(["train", "--data", str(tmp_path), *TRAIN, "--out", str(tmp_path / "run")])
    assert "is a folder" in message
    message = cli_error(
        ["collect", "--env", "IPECeiling-v0", "--config", str(tmp_path), "--out", str(tmp_path / "c.parquet")]
    )
    assert "is a folder" in message


def test_an_example_or_benchmark_reports_a_user_mistake_as_one_line(capsys, monkeypatch):
    import subprocess
    import sys
    from pathlib import Path

    from ipe_gym.cli import run_script

    def mistaken() -> None:
        raise FileNotFoundError("models folder nowhere holds no temporal estimator")

    monkeypatch.setattr(sys, "argv", ["wall_side_in_loop.py"])
    with pytest.raises(SystemExit) as ended:
        run_script(mistaken)
    assert ended.value.code == 2
    assert capsys.readouterr().err == "wall_side_in_loop.py: error: models folder nowhere holds no temporal estimator\n"

    def interrupted() -> None:
        raise KeyboardInterrupt

    with pytest.raises(SystemExit) as ended:
        run_script(interrupted)
    assert ended.value.code == 130
    assert capsys.readouterr().err == "wall_side_in_loop.py: interrupted by SIGINT\n"
    # the same through a real script: an unknown task, found by the library, not by argparse
    root = Path(__file__).resolve().parents[1]
    script = root / "examples" / "collisions_in_loop.py"
    run = subprocess.run(
        [sys.executable, str(script), str(root / "docs"), "--task", "nosuch"], capture_output=True, text=True
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.startswith("collisions_in_loop.py: error: unknown task 'nosuch'")


def test_separation_study_refuses_a_baseline_of_another_seed_before_flying(tmp_path):
    """The study reuses what it flew before in --out. A baseline of another --seed was reused
    before (and a dataset of another --trials); make_baseline and collect now refuse both."""
    import subprocess
    import sys
    from pathlib import Path

    from ipe_gym.data.baseline_flights import make_baseline

    stale = tmp_path / "study" / "default" / "baseline.json"
    stale.parent.mkdir(parents=True)
    # the script's own baseline flights, at another seed
    make_baseline("IPEGround-v0", stale, 2, 30.0, seed=5, workers=1, config={"realism": "ideal"}, progress=False)
    script = Path(__file__).resolve().parents[1] / "examples" / "separation_study.py"
    run = subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path / "study"), "--seed", "0"], capture_output=True, text=True
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert f"{stale} holds a baseline fitted on other flights (seed: 5 -> 0; trial_seeds:" in run.stderr
    assert run.stderr.rstrip().endswith("use another --out")  # the script has no --overwrite to offer
    assert sorted(p.name for p in stale.parent.iterdir()) == ["baseline.json"]  # nothing flown


def test_a_checkpoint_holding_more_than_tensors_is_one_line_without_torchs_advice(tmp_path):
    """torch's message offers to load such a file with weights_only=False, i.e. to run its code; the
    temporal estimator's loader let it through as a traceback."""
    import fractions

    import torch

    from ipe_gym.learning.ensemble import Ensemble
    from ipe_gym.learning.temporal import TemporalEstimator

    foreign = tmp_path / "estimator.pt"
    torch.save({"format": fractions.Fraction(1, 2)}, foreign)
    for load in (Ensemble.load, TemporalEstimator.load):
        with pytest.raises(ValueError) as raised:
            load(foreign)
        message = str(raised.value)
        assert str(foreign) in message and "does not read as tensors and plain values" in message
        assert "\n" not in message and "weights_only" not in message
