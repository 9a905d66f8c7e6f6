"""Videos of ``rgb_array`` frames: MP4 through imageio-ffmpeg when it is installed, else GIF.

imageio-ffmpeg is the ``video`` extra (``pip install "ipe-gym[video]"``): its wheel ships a static
ffmpeg binary (about 170 MB unpacked), too heavy to impose on every install, so without it a video
is an animated GIF written with Pillow (a dependency of matplotlib). The same extra brings moviepy,
with which Gymnasium's own ``RecordVideo`` wrapper writes its MP4 files.

Every file is written atomically (:mod:`ipe_gym.atomic`).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ipe_gym.atomic import atomic_path, write_bytes

VIDEO_FORMATS = ("mp4", "gif")
INSTALL_HINT = 'pip install "ipe-gym[video]"'


def mp4_available() -> bool:
    """Whether imageio-ffmpeg (and so its bundled ffmpeg) can be imported."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def default_video_format() -> str:
    """``"mp4"`` when imageio-ffmpeg is importable, ``"gif"`` otherwise."""
    return "mp4" if mp4_available() else "gif"


def resolve_video_format(video_format: str | None) -> str:
    """``video_format`` checked (``mp4`` or ``gif``), or the default for None; asking for MP4
    without imageio-ffmpeg is a ValueError naming the install line."""
    if video_format is None:
        return default_video_format()
    if video_format not in VIDEO_FORMATS:
        raise ValueError(f"video format must be one of {', '.join(VIDEO_FORMATS)}, got {video_format!r}")
    if video_format == "mp4" and not mp4_available():
        raise ValueError(f"MP4 video needs imageio-ffmpeg: {INSTALL_HINT} (or ask for gif)")
    return video_format


def _checked_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    if len(frames) == 0:
        raise ValueError("no frames to write")
    arrays = [np.asarray(frame) for frame in frames]
    shape = arrays[0].shape
    if len(shape) != 3 or shape[2] != 3:
        raise ValueError(f"frames must be height x width x 3 RGB arrays, got shape {shape}")
    for k, frame in enumerate(arrays):
        if frame.shape != shape:
            raise ValueError(f"frame {k} has shape {frame.shape}, frame 0 {shape}: all frames must be the same size")
        if frame.dtype != np.uint8:
            raise ValueError(f"frames must be uint8 (what render() returns), frame {k} is {frame.dtype}")
    return arrays


def write_video(path: str | Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Write ``frames`` (``rgb_array`` renders, uint8 height x width x 3) at ``fps`` frames per
    second to ``path``, atomically; the suffix chooses the format: ``.mp4`` (H.264, yuv420p, which
    every player reads; needs imageio-ffmpeg) or ``.gif``. H.264 in yuv420p needs an even width and
    height, so an odd one is padded with a copy of the last row or column. Returns ``path``."""
    path = Path(path)
    video_format = path.suffix.lower().lstrip(".")
    if video_format not in VIDEO_FORMATS:
        raise ValueError(f"a video path must end in .mp4 or .gif, got {path.name!r}")
    resolve_video_format(video_format)
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    arrays = _checked_frames(frames)
    if video_format == "gif":
        _write_gif(path, arrays, fps)
    else:
        _write_mp4(path, arrays, fps)
    return path


def _write_gif(path: Path, frames: list[np.ndarray], fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    buffer = io.BytesIO()
    # GIF counts frame durations in hundredths of a second
    duration = max(10, int(round(100 / fps)) * 10)
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    write_bytes(path, buffer.getvalue())


def _write_mp4(path: Path, frames: list[np.ndarray], fps: float) -> None:
    import imageio_ffmpeg

    height, width = frames[0].shape[:2]
    odd = bool(height % 2 or width % 2)
    with atomic_path(path) as tmp:
        # the temporary name ends in .tmp, so the container is named; faststart puts the index first,
        # so a browser plays the file while it loads
        writer = imageio_ffmpeg.write_frames(
            str(tmp),
            (width + width % 2, height + height % 2),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            quality=7,
            macro_block_size=1,
            ffmpeg_log_level="error",
            output_params=["-f", "mp4", "-movflags", "+faststart"],
        )
        writer.send(None)  # start ffmpeg
        try:
            for frame in frames:
                if odd:
                    frame = np.pad(frame, ((0, height % 2), (0, width % 2), (0, 0)), mode="edge")
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()
