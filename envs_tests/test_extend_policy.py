"""A user's policy, added from outside the package with one class and one registration call
(examples/extend_policy.py), is flown by ``ipe-gym benchmark`` beside the built-ins."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from ipe_gym.avoidance.benchmark import task_env_info
from ipe_gym.avoidance.policies import make_policy, policy_names
from ipe_gym.cli import main
from ipe_gym.components import REGISTRY
from ipe_gym.plugins import plugins

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "extend_policy.py"


@pytest.fixture
def registry_as_found():
    before = REGISTRY.names("policy")
    assert "brake" not in before
    yield
    assert REGISTRY.names("policy") == before


def test_the_benchmark_flies_a_plugin_policy_beside_the_built_ins(tmp_path, capsys, registry_as_found, cli_error):
    argv = [
        "--plugin",
        str(EXAMPLE),
        "benchmark",
        "--task",
        "ground",
        "--policies",
        "none,brake",
        "--episodes",
        "1",
        "--workers",
        "1",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "ground" / "summary.json").read_text())["policies"]
    assert list(summary) == ["none", "brake"]
    assert any(line.startswith("brake ") for line in capsys.readouterr().out.splitlines())  # the printed table
    assert "brake" in (tmp_path / "ground" / "summary.md").read_text()
    # the straight line runs into the ramp; braking 0.12 m short and climbing away keeps clear of it
    assert summary["none"]["collision_rate"] == 1.0
    assert summary["brake"]["collision_rate"] == 0.0
    assert summary["brake"]["min_clearance"][0] > max(0.05, 2 * summary["none"]["min_clearance"][0])


def test_the_plugin_policy_acts_as_its_rule_says(registry_as_found):
    with plugins([str(EXAMPLE)]):
        assert policy_names()[-1] == "brake"
        config = {"policies": {"brake": {"distance": 0.2}}}
        policy = make_policy("brake", "ground", task_env_info("ground"), config=config)
    assert policy.needs_oracle and policy.label == "brake" and policy.settings.distance == 0.2
    full = policy.max_speed  # m/s of a full action
    goal = np.array([1.0, 0.0, 0.0])

    def act(distances, wall_direction=(0.0, 0.0, 0.0)):
        return policy.act(
            {"true_distance": np.array(distances), "wall_direction": np.array(wall_direction), "goal_delta": goal}
        )

    np.testing.assert_allclose(act([0.3, 0.3, 0.3]), [0.15 / full, 0.0, 0.0], rtol=1e-6)  # the capped attraction
    np.testing.assert_allclose(act([0.19, 0.3, 0.3]), [0.0, 0.0, 0.1 / full], rtol=1e-6)  # up, off the ground
    np.testing.assert_allclose(act([0.3, 0.1, 0.3]), [0.0, 0.0, -0.1 / full], rtol=1e-6)  # down, off the ceiling
    np.testing.assert_allclose(act([0.3, 0.15, 0.05], (0.0, 1.0, 0.0)), [0.0, -0.1 / full, 0.0], rtol=1e-6)


def test_a_policy_config_is_validated_by_its_class(registry_as_found):
    with plugins([str(EXAMPLE)]):
        with pytest.raises(ValueError, match="unknown config key 'policies.brake.distnce'"):
            make_policy("brake", "ground", task_env_info("ground"), config={"policies": {"brake": {"distnce": 0.2}}})
        with pytest.raises(ValueError, match="config key 'policies.brake.speed'"):
            make_policy("brake", "ground", task_env_info("ground"), config={"policies": {"brake": {"speed": -1.0}}})
    with pytest.raises(ValueError, match="unknown config key 'policies.brake'"):  # not registered without the plugin
        make_policy("none", "ground", task_env_info("ground"), config={"policies": {"brake": {}}})
    # a policy without settings refuses a key too (they were ignored), whichever policy is built
    for built in ("pf-oracle", "none"):
        with pytest.raises(
            ValueError, match=r"'policies.pf-oracle.max_speed' \('policies.pf-oracle' takes no settings"
        ):
            make_policy(built, "ground", task_env_info("ground"), config={"policies": {"pf-oracle": {"max_speed": 1}}})
    make_policy("none", "ground", task_env_info("ground"), config={"policies": {"pf-oracle": {}}})  # empty is fine


def test_the_help_and_the_unknown_policy_error_list_the_registry(capsys, registry_as_found, cli_error):
    with pytest.raises(SystemExit) as exit_:
        main(["--plugin", str(EXAMPLE), "benchmark", "--help"])
    assert exit_.value.code == 0
    out = "".join(capsys.readouterr().out.split())  # however argparse wraps it

    def printed(text):
        return "".join(text.split()) in out

    assert printed(
        "comma list of none, pf-oracle, pf-dnn, pf-power, pf-temporal, pf-temporal-mean, ppo, sac, brake (or ppo=PATH, sac=PATH)"
    )
    assert printed("brake the attraction; nearer than policies.brake.distance to a surface, stop and back away")
    message = cli_error(["benchmark", "--task", "ground", "--policies", "pf-magic", "--episodes", "1"])
    assert (
        "unknown policy 'pf-magic'; known: none, pf-oracle, pf-dnn, pf-power, pf-temporal, pf-temporal-mean, ppo, sac"
        in message
    )


def test_plugin_mistakes_are_one_line_errors(tmp_path, capsys, registry_as_found, cli_error):
    missing = tmp_path / "missing.py"
    assert cli_error(["--plugin", str(missing), "benchmark"]) == f"ipe-gym: error: plugin {missing} does not exist"
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('boom')\n")
    message = cli_error(["--plugin", str(broken), "benchmark"])
    assert message == f"ipe-gym: error: plugin {broken} failed: RuntimeError: boom"
    typo = tmp_path / "typo.py"
    typo.write_text("def broken(:\n")
    assert f"plugin {typo} failed: SyntaxError" in cli_error(["--plugin", str(typo), "benchmark"])
    # a second policy of a built-in's name is refused, and the first plugin's registration undone
    clash = tmp_path / "clash.py"
    clash.write_text(
        "from ipe_gym.avoidance.field_policies import BlindPolicy\nfrom ipe_gym.components import register\n\n"
        "class Other(BlindPolicy):\n    name = 'none'\n\nregister(Other)\n"
    )
    message = cli_error(["--plugin", str(EXAMPLE), "--plugin", str(clash), "benchmark"])
    assert f"plugin {clash} failed: ValueError: a policy named 'none' is already registered" in message
    # the same file named twice, however spelled, runs once (its second run clashed with its first)
    with pytest.raises(SystemExit) as exit_:
        main(["--plugin", str(EXAMPLE), "--plugin", os.path.relpath(EXAMPLE), "benchmark", "--help"])
    assert exit_.value.code == 0 and "brake" in capsys.readouterr().out


def test_the_built_ins_register_in_their_order_and_their_old_import_path_works():
    """The built-in policies live in field_policies and agent_policies; the registry lists them
    as it did when they were in policies, and user code importing them from there still runs."""
    from ipe_gym.avoidance import agent_policies, field_policies, policies

    assert policy_names()[:8] == (
        "none",
        "pf-oracle",
        "pf-dnn",
        "pf-power",
        "pf-temporal",
        "pf-temporal-mean",
        "ppo",
        "sac",
    )
    assert policies.FieldPolicy is field_policies.FieldPolicy
    assert policies.TemporalPolicy is field_policies.TemporalPolicy
    assert policies.SACPolicy is agent_policies.SACPolicy
    with pytest.raises(AttributeError, match="no attribute 'NoSuchPolicy'"):
        _ = policies.NoSuchPolicy
