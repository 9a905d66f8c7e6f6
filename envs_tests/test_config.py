import math

import pytest
import yaml

from ipe_gym.config import build_config, merge


def test_defaults_merge_vehicle_and_scene():
    cfg = build_config("ceiling")
    assert cfg["vehicle"] == "cf134"
    assert cfg["motor"]["max_thrust"] == pytest.approx(0.85)
    assert [o["type"] for o in cfg["scene"]["obstacles"]] == ["ground", "ceiling"]


def test_override_subset_keeps_the_rest():
    cfg = build_config("ceiling", {"motor": {"time_constant": 0.03}})
    assert cfg["motor"]["time_constant"] == 0.03
    assert cfg["motor"]["max_thrust"] == pytest.approx(0.85)


def test_unknown_key_names_the_dotted_path():
    with pytest.raises(ValueError, match=r"'motor\.time_constnat'"):
        build_config("ceiling", {"motor": {"time_constnat": 0.03}})
    with pytest.raises(ValueError, match=r"'not_a_section'"):
        build_config("ceiling", {"not_a_section": 1})


@pytest.mark.parametrize(
    "override, key",
    [
        ({"motor": {"max_thrust": "lots"}}, "motor.max_thrust"),
        ({"motor": {"max_thrust": math.nan}}, "motor.max_thrust"),
        ({"control": {"position": {"kp": [1.0, 2.0]}}}, "control.position.kp"),
        ({"wake": {"enabled": 1.0}}, "wake.enabled"),
        ({"sensors": 3}, "sensors"),
    ],
)
def test_bad_values_name_the_key(override, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        build_config("ceiling", override)


def test_yaml_file_override_and_missing_file(tmp_path):
    path = tmp_path / "over.yaml"
    path.write_text(yaml.safe_dump({"noise_scale": 0.5}))
    assert build_config("ground", path)["noise_scale"] == 0.5
    with pytest.raises(FileNotFoundError, match="does_not_exist.yaml"):
        build_config("ground", tmp_path / "does_not_exist.yaml")
    with pytest.raises(IsADirectoryError, match="is a folder"):
        build_config("ground", tmp_path)
    with pytest.raises(TypeError, match="config must be a mapping, a path to a YAML file or None, got list"):
        build_config("ground", [1, 2])
    binary = tmp_path / "data.parquet"  # a binary file given for a config: named, not a codec's message alone
    binary.write_bytes(b"PAR1\xa4\xff\x00")
    with pytest.raises(ValueError, match=f"{binary} is not a YAML file \\(not UTF-8 text\\)"):
        build_config("ground", binary)


def test_vehicle_swap_brings_that_vehicles_defaults():
    cfg = build_config("ceiling", {"vehicle": "quad1250"})
    assert cfg["vehicle"] == "quad1250"
    assert cfg["motor"]["max_thrust"] == pytest.approx(6.5)
    with pytest.raises(ValueError, match="config key 'vehicle' must be one of cf134, quad1250, got 'quad9'"):
        build_config("ceiling", {"vehicle": "quad9"})


def test_unknown_scene_and_user_scene_file(tmp_path):
    with pytest.raises(ValueError, match="unknown scene 'moon'"):
        build_config("moon")
    scene = {
        "vehicle": "cf134",
        "arena": {"low": [-1, -1, 0], "high": [1, 1, 2]},
        "start": {"position": [0, 0, 0.5], "yaw": 0.0},
        "obstacles": [{"type": "ground", "height": 0.0}],
    }
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(scene))
    cfg = build_config(path)
    assert cfg["scene"]["arena"]["high"] == [1, 1, 2]
    del scene["arena"]
    path.write_text(yaml.safe_dump(scene))
    with pytest.raises(ValueError, match=r"scene\.arena"):
        build_config(path)


def test_merge_does_not_mutate_defaults():
    defaults = {"a": {"b": 1.0}}
    merged = merge(defaults, {"a": {"b": 2.0}})
    assert merged["a"]["b"] == 2.0 and defaults["a"]["b"] == 1.0
