"""MP4 videos of evaluation episodes from offscreen rendering (``impedance-gym eval --video N``).

Each configuration's env is built with ``render_mode="rgb_array"`` (robosuite's
offscreen renderer, 320x240 from the task's camera; without a GPU MuJoCo
renders with ``MUJOCO_GL=osmesa`` or Mesa's EGL, about 70 ms a frame) and
replays the first N episodes of the evaluation, in its order, through the
one rollout loop (:func:`impedance_gym.policies.run_episode`; episode i of
seed s is reset with seed ``1000 * s + i``): the same episodes the metrics
describe, since rendering does not change the rollout. Frames are written
with imageio's ffmpeg plugin (the ``eval`` extra: imageio, imageio-ffmpeg).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np

from ...policies.rollout import episode_seed, run_episode
from ..configs.configuration import Configuration


class VideoUnavailableError(RuntimeError):
    """MP4 videos cannot be written here: the env cannot render rgb_array frames, or imageio-ffmpeg is missing."""


def check_renderable(env_id: str) -> None:
    """Raise :class:`VideoUnavailableError` unless ``env_id``'s class lists ``"rgb_array"`` in its render modes."""
    from gymnasium.envs.registration import load_env_creator

    creator = load_env_creator(gym.spec(env_id).entry_point)
    modes = getattr(creator, "metadata", {}).get("render_modes", [])
    if "rgb_array" not in modes:
        raise VideoUnavailableError(f"{env_id} cannot render video frames (render modes: {modes}, need 'rgb_array')")


def _writer():
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (imageio's MP4 backend)
    except ImportError as error:
        raise VideoUnavailableError(
            "MP4 videos need imageio and imageio-ffmpeg: pip install 'impedance_gym[eval]'"
        ) from error
    return imageio


def episode_order(seeds: Sequence[int], episodes: int, count: int) -> list[tuple[int, int]]:
    """The first ``count`` (seed, episode) pairs of an evaluation of ``episodes`` per seed, in run order."""
    return [(seed, episode) for seed in seeds for episode in range(episodes)][:count]


def video_name(label: str, seed: int, episode: int) -> str:
    """File name of one episode's video: the label with runs of unsafe characters as ``_``."""
    stem = re.sub(r"[^A-Za-z0-9.=-]+", "_", label).strip("_")
    return f"{stem}_seed{seed}_ep{episode}.mp4"


def record_videos(
    configs: Sequence[Configuration], seeds: Sequence[int], episodes: int, count: int, out_dir: Path
) -> list[Path]:
    """Render the first ``count`` episodes of each configuration to ``out_dir/<label>_seed<s>_ep<i>.mp4``
    (one frame after reset and after every step, at the env's control rate); returns the files in order.

    Raises:
        ValueError: ``count`` < 1.
        VideoUnavailableError: imageio-ffmpeg missing.
    """
    if count < 1:
        raise ValueError(f"video count must be at least 1, got {count}")
    imageio = _writer()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for config in configs:
        rendering = dataclasses.replace(config, env_kwargs=(*config.env_kwargs, ("render_mode", "rgb_array")))
        policy, env = rendering.build()
        try:
            fps = float(env.unwrapped.control_freq)
            for seed, episode in episode_order(seeds, episodes, count):
                frames: list[np.ndarray] = []
                run_episode(policy, env, episode_seed(seed, episode), on_step=lambda e, f=frames: f.append(e.render()))
                path = out_dir / video_name(config.label, seed, episode)
                # 320x240 is a multiple of 16, so ffmpeg keeps the size; yuv420p plays in browsers.
                imageio.mimwrite(path, np.stack(frames), fps=fps, codec="libx264", macro_block_size=16,
                                 pixelformat="yuv420p")  # fmt: skip
                written.append(path)
        finally:
            env.close()
    return written
