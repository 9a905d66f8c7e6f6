"""Mistakes that used to be accepted silently are errors that name what is wrong (issue 11, section 8),
and the demo's pictures show all of their titles and say which obstacle they show (section 9)."""

import copy
import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
import yaml

from ipe_gym.asset_files import scene_file, scene_names
from ipe_gym.envs.base import IPEEnv

CF134_DISK_TOP = 0.022  # assets/vehicles/cf134.xml: rotor plane 2 cm above the centre of mass, disks 2 mm half-thick
CF134_HUB_X = 0.0575
CF134_RADIUS = 0.0381


def _scene_yaml(tmp_path, name="ceiling", **changes):
    scene = yaml.safe_load(scene_file(name).read_text())
    scene.update(changes)
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(scene))
    return path


def test_unknown_top_level_scene_key_names_the_key(tmp_path):
    path = _scene_yaml(tmp_path, goal=[[0.0, 0.0, 1.0]])  # a typo of 'goals'
    with pytest.raises(ValueError, match=r"unknown config key 'scene\.goal' .*known keys here: .*goals"):
        IPEEnv(scene=path)


def test_every_shipped_scene_uses_only_known_keys():
    names = scene_names()
    assert {"ground", "ceiling", "procedural", "ceiling_feature"} <= set(names)  # the folder is read
    for name in names:
        IPEEnv(scene=name).close()


@pytest.mark.parametrize(
    "position, obstacle, state",
    [
        ((0.0, 0.0, 1.49), r"scene\.obstacles\[1\]' \(a ceiling\)", "inside"),  # the body pokes 2 mm into the plate
        ((0.0, 0.0, 1.5 - CF134_DISK_TOP), r"scene\.obstacles\[1\]' \(a ceiling\)", "touching"),  # disk top on the face
        ((0.0, 0.0, 0.005), r"scene\.obstacles\[0\]' \(a ground\)", "inside"),
    ],
)
def test_reset_position_in_or_on_an_obstacle_names_it(position, obstacle, state):
    env = gym.make("IPECeiling-v0")
    with pytest.raises(ValueError, match=rf"reset option 'position' .* {state} '{obstacle}"):
        env.reset(seed=0, options={"position": position})
    # a millimetre clear of the plate is a valid start
    _, info = env.reset(seed=0, options={"position": (0.0, 0.0, 1.5 - CF134_DISK_TOP - 0.001)})
    assert not info["collision"]


def test_reset_inside_a_wall_and_a_ramp_names_them():
    env = gym.make("IPEWall-v0")  # face at x = 0.5: the front rotor disks reach x + hub + R
    with pytest.raises(ValueError, match=r"inside 'scene\.obstacles\[1\]' \(a wall\)"):
        env.reset(seed=0, options={"position": (0.5 - CF134_HUB_X - CF134_RADIUS + 0.01, 0.0, 1.0)})
    env.reset(seed=0, options={"position": (0.5 - CF134_HUB_X - CF134_RADIUS - 0.001, 0.0, 1.0)})
    course = gym.make(
        "IPECourse-v0",
        config={
            "scene": {
                "obstacles": [
                    {"type": "ground", "height": 0.0},
                    {
                        "type": "ramp",
                        "start": [-1.0, 0.0],
                        "length": 0.8,
                        "width": 0.8,
                        "rise": 0.3,
                        "platform_length": 0.8,
                    },
                ]
            }
        },
    )
    # over the middle of the slope its surface is 0.15 m up, and the vehicle's body 0.012 m below its centre
    with pytest.raises(ValueError, match=r"scene\.obstacles\[1\]' \(a ramp\)"):
        course.reset(seed=0, options={"position": (-0.6, 0.0, 0.15)})


def test_scene_start_inside_an_obstacle_names_the_start_key():
    env = gym.make("IPECeiling-v0", config={"scene": {"start": {"position": [0.0, 0.0, 1.495]}}})
    with pytest.raises(ValueError, match=r"config key 'scene\.start\.position' .* inside 'scene\.obstacles\[1\]'"):
        env.reset(seed=0)


def test_vector_env_refuses_a_start_in_an_obstacle():
    envs = gym.make_vec("IPECeiling-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=r"scene\.obstacles\[1\]' \(a ceiling\)"):
        envs.reset(seed=0, options={"position": (0.0, 0.0, 1.49)})


@pytest.mark.parametrize(
    "env_id", ["IPEGroundAvoid-v0", "IPECeilingAvoid-v0", "IPEWallAvoid-v0", "IPECourse-v0", "IPEMaze-v0"]
)
def test_jittered_starts_of_the_shipped_tasks_are_clear_of_obstacles(env_id):
    env = gym.make(env_id)
    for seed in range(40):
        _, info = env.reset(seed=seed)  # raises if a draw put the vehicle in or on an obstacle
        assert not info["collision"]


def test_goal_outside_the_arena_names_the_goal():
    with pytest.raises(
        ValueError, match=r"config key 'scene\.goals\[1\]' = \[1\.3, -0\.2, 2\.5\] is outside the arena"
    ):
        gym.make("IPECourse-v0", config={"scene": {"goals": [[0.35, -0.55, 0.45], [1.3, -0.2, 2.5]]}})


def test_unknown_camera_name_is_an_error_listing_the_cameras():
    with pytest.raises(ValueError, match=r"unknown camera_name 'overveiw'.*overview, chase"):
        gym.make("IPECeiling-v0", render_mode="rgb_array", camera_name="overveiw")
    env = gym.make("IPECeiling-v0", render_mode="rgb_array", camera_name="overview", width=64, height=48)
    env.reset(seed=0)
    assert env.render().shape == (48, 64, 3)
    env.close()


def test_deepcopy_of_a_reset_env_is_refused_and_of_a_fresh_env_still_works():
    env = gym.make("IPECeiling-v0")
    fresh = copy.deepcopy(env)  # never reset: a copy is another never-reset env with the same arguments
    assert fresh.unwrapped is not env.unwrapped and fresh.unwrapped.config == env.unwrapped.config
    obs, _ = fresh.reset(seed=0)
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    with pytest.raises(TypeError, match=r"deepcopy .* reset.*gym\.make.*reset\(seed=\.\.\.\)"):
        copy.deepcopy(env)
    with pytest.raises(TypeError, match="deepcopy"):
        copy.deepcopy(env.unwrapped)


@pytest.mark.parametrize(
    "environ, message",
    [
        ({"MUJOCO_GL": "egl", "DISPLAY": ":0"}, "MUJOCO_GL='egl'"),
        ({}, "neither DISPLAY nor WAYLAND_DISPLAY"),
    ],
)
def test_human_rendering_without_a_display_is_a_clear_error(monkeypatch, environ, message):
    for key in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(key, raising=False)
    for key, value in environ.items():
        monkeypatch.setenv(key, value)
    monkeypatch.setattr(sys, "platform", "linux")
    from ipe_gym.envs.base import check_display

    with pytest.raises(RuntimeError, match=message):
        check_display()
    with pytest.raises(RuntimeError, match=message):
        gym.make("IPECeiling-v0", render_mode="human")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display variables are those of Linux")
def test_human_rendering_without_a_display_does_not_abort_the_interpreter():
    """Before the check, GLFW's failed window creation hit an assertion that killed the process."""
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    script = textwrap.dedent("""
        import gymnasium as gym, ipe_gym
        try:
            env = gym.make("IPECeiling-v0", render_mode="human")
            env.reset(seed=0)
            env.render()
        except RuntimeError as exc:
            print("refused:", exc)
    """)
    done = subprocess.run([sys.executable, "-c", script], env=environ, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "refused: render_mode='human' needs a display" in done.stdout


def _synthetic_flight():
    from ipe_gym.demo import SinusoidFlight

    t = np.linspace(0.0, 60.0, 1200)
    ratio = 3.8 + 2.5 * np.sin(2 * np.pi * t / 20.0)
    return SinusoidFlight(t, ratio, 0.62 - 0.004 / ratio, 1.4 - 0.0381 * ratio)


def test_every_title_of_the_demo_plot_fits_inside_the_figure():
    from ipe_gym.demo import flight_figure

    fig = flight_figure(_synthetic_flight())
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    for ax in fig.axes:
        for text in (ax.title, ax.xaxis.label, ax.yaxis.label):
            if text.get_text():
                extent = text.get_window_extent(renderer)
                assert box.x0 - 0.5 <= extent.x0 and extent.x1 <= box.x1 + 0.5, text.get_text()
                assert box.y0 - 0.5 <= extent.y0 and extent.y1 <= box.y1 + 0.5, text.get_text()


@pytest.mark.parametrize("obstacle", ["ground", "ceiling", "wall"])
def test_traces_name_the_obstacle_they_show(obstacle):
    from ipe_gym.data.plots import traces_figure

    trial = np.repeat([3, 5], 50)
    truth = np.tile(np.linspace(0.1, 0.3, 50), 2)
    fig = traces_figure(
        {"trial": trial, "truth": truth, "median_prediction": truth + 0.01},
        "I5",
        obstacle,
        {"trial": trial, "estimate": truth - 0.01},
    )
    assert f"{obstacle} distance" in fig._suptitle.get_text().lower()
    assert len(fig.axes) == 2
    for ax in fig.axes:
        assert ax.get_ylabel() == f"{obstacle} distance (m)"
        assert f"true {obstacle} distance" in [line.get_label() for line in ax.get_lines()]
