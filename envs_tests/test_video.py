"""Video: ipe_gym.video's MP4 and GIF writers, the GIF fallback without imageio-ffmpeg, and
Gymnasium's RecordVideo on every registered env id (offscreen, EGL as conftest sets)."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RecordVideo

import ipe_gym
from ipe_gym.avoidance.benchmark import benchmark
from ipe_gym.video import default_video_format, write_video

imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")  # the video extra, in the test extra


def _decode(path) -> tuple[dict, list[np.ndarray]]:
    """The MP4's metadata and its frames as height x width x 3 arrays, decoded by the bundled ffmpeg."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return meta, [np.frombuffer(frame, np.uint8).reshape(height, width, 3) for frame in reader]


def _frames(count: int, height: int, width: int) -> list[np.ndarray]:
    """Frames that differ from one another: a bright square moving over a gradient."""
    base = np.zeros((height, width, 3), np.uint8)
    base[..., 0] = np.linspace(0, 200, width, dtype=np.uint8)[None, :]
    base[..., 2] = np.linspace(200, 0, height, dtype=np.uint8)[:, None]
    frames = []
    for k in range(count):
        frame = base.copy()
        frame[4:12, 2 * k : 2 * k + 8] = 255
        frames.append(frame)
    return frames


def test_mp4_decodes_to_the_frames_written(tmp_path):
    frames = _frames(15, 48, 64)
    path = write_video(tmp_path / "clip.mp4", frames, fps=10)
    meta, decoded = _decode(path)
    assert meta["size"] == (64, 48) and meta["fps"] == 10 and len(decoded) == 15
    for original, back in zip(frames, decoded, strict=True):  # lossy, but each frame is its own picture
        assert np.abs(original.astype(int) - back).mean() < 6
    assert np.abs(decoded[0].astype(int) - frames[-1]).mean() > 2 * np.abs(decoded[0].astype(int) - frames[0]).mean()
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]  # no temporary file left


def test_mp4_of_an_odd_size_is_padded_to_an_even_one(tmp_path):
    frames = _frames(3, 27, 35)
    meta, decoded = _decode(write_video(tmp_path / "odd.mp4", frames, fps=5))
    assert meta["size"] == (36, 28) and len(decoded) == 3
    assert np.abs(decoded[1][:27, :35].astype(int) - frames[1]).mean() < 8


def test_gif_holds_every_frame_at_the_rate(tmp_path):
    from PIL import Image

    frames = _frames(6, 20, 30)
    with Image.open(write_video(tmp_path / "clip.gif", frames, fps=10)) as gif:
        assert gif.n_frames == 6 and gif.size == (30, 20) and gif.info["duration"] == 100
        gif.seek(3)
        assert np.abs(np.asarray(gif.convert("RGB")).astype(int) - frames[3]).mean() < 6


@pytest.mark.parametrize(
    "frames, message",
    [
        ([], "no frames"),
        ([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 6, 3), np.uint8)], "frame 1 has shape"),
        ([np.zeros((4, 4), np.uint8)], "height x width x 3"),
        ([np.zeros((4, 4, 3), np.float32)], "uint8"),
    ],
)
def test_bad_frames_are_refused_without_a_file(tmp_path, frames, message):
    with pytest.raises(ValueError, match=message):
        write_video(tmp_path / "bad.mp4", frames, fps=10)
    assert list(tmp_path.iterdir()) == []


def test_a_path_must_name_a_known_format(tmp_path):
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        write_video(tmp_path / "clip.avi", _frames(2, 8, 8), fps=10)


def test_without_imageio_ffmpeg_gif_is_the_default_and_mp4_names_the_extra(tmp_path, monkeypatch):
    assert default_video_format() == "mp4"
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import now raises ImportError
    assert default_video_format() == "gif"
    with pytest.raises(ValueError, match=r'pip install "ipe-gym\[video\]"'):
        write_video(tmp_path / "clip.mp4", _frames(2, 8, 8), fps=10)
    # the benchmark refuses before it flies an episode, so nothing is written
    with pytest.raises(ValueError, match=r'pip install "ipe-gym\[video\]"'):
        benchmark("ground", ["none"], 1, tmp_path / "bench", workers=1, video="mp4", progress=False)
    assert not (tmp_path / "bench").exists()
    write_video(tmp_path / "clip.gif", _frames(2, 8, 8), fps=10)
    assert (tmp_path / "clip.gif").read_bytes()[:6] == b"GIF89a"


@pytest.mark.parametrize("env_id", list(ipe_gym.ENV_IDS))
def test_record_video_writes_a_decodable_mp4_for_every_env_id(tmp_path, env_id):
    steps, width, height = 5, 96, 64
    env = gym.make(env_id, render_mode="rgb_array", width=width, height=height, max_episode_steps=steps)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda episode: episode == 0, disable_logger=True)
    env.reset(seed=0)
    first = env.render()
    taken = 0
    while True:
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        taken += 1
        if terminated or truncated:
            break
    fps = env.metadata["render_fps"]
    env.close()  # writes the episode's video
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"]
    meta, decoded = _decode(videos[0])
    # RecordVideo keeps the reset frame and one per step
    assert taken == steps and len(decoded) == steps + 1
    assert meta["size"] == (width, height) and meta["fps"] == fps
    assert np.std(first) > 5 and np.abs(decoded[0].astype(int) - first).mean() < 8


def test_benchmark_video_option_takes_an_optional_format():
    from ipe_gym.cli import build_parser

    parse = build_parser().parse_args
    assert parse(["benchmark"]).video is False
    assert parse(["benchmark", "--video", "--seed", "3"]).video is True  # the default format (mp4 here)
    assert parse(["benchmark", "--video", "gif"]).video == "gif"


def test_an_unknown_video_format_is_one_error_line(cli_error):
    assert "--video: invalid choice: 'avi'" in cli_error(["benchmark", "--video", "avi"])
