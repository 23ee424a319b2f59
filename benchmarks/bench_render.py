"""What a video costs: env steps with and without frames, and frames per second of wall time.

For the side and chase cameras at `--size`, `--fps` frames per simulated second: the wall
time of one env step (1 s simulated) without frames and with them, interleaved in rounds
so that the machine's noise hits both alike, the time of one frame (their difference per
frame), the frames per second of wall time, and the time and size of writing them as a
GIF with services/video.py's overlay. The steps play the hand-made feedback from the same seed.

Usage, from the repository root:
    python -m benchmarks.bench_render [--rounds 3] [--steps 5] [--fps 25] [--size 640 360]
"""
import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the ids)
from services import video
from envs.baselines import yaw_feedback

SEED = 100


def steps(env, n):
    """(wall time per step, the frames taken): n steps of the feedback from SEED."""
    obs, _ = env.reset(seed=SEED)
    frames, start, done = [], time.perf_counter(), 0
    for _ in range(n):
        obs, _, terminated, truncated, info = env.step(yaw_feedback(obs))
        frames += info.get("frames", [])
        done += 1
        if terminated or truncated:
            break
    return (time.perf_counter() - start) / done, frames


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--fps", type=float, default=25.0)
    parser.add_argument("--size", type=int, nargs=2, default=(640, 360))
    args = parser.parse_args()
    plain = gym.make("Laelaps-Ramp10-v0")
    for camera in ("side", "chase"):
        filmed = gym.make("Laelaps-Ramp10-v0", render_mode="rgb_array", camera=camera,
                          frame_size=tuple(args.size), frame_every=1.0 / args.fps)
        without, with_frames = [], []
        for _ in range(args.rounds):
            without.append(steps(plain, args.steps)[0])
            t, frames = steps(filmed, args.steps)
            with_frames.append(t)
        per_step = len(frames) / max(1, round(len(frames) / args.fps))
        t_plain, t_film = np.median(without), np.median(with_frames)
        per_frame = (t_film - t_plain) / per_step
        print(f"{camera} camera, {args.size[0]}x{args.size[1]}, {args.fps:g} frames per "
              f"simulated s: a step {t_plain * 1e3:.0f} ms without frames, "
              f"{t_film * 1e3:.0f} ms with them; {per_frame * 1e3:.1f} ms a frame; "
              f"{per_step / t_film:.1f} frames per s of wall time (medians of {args.rounds})")
        start = time.perf_counter()
        images = [video.annotate(f, 1, 0.0, "feedback") for f in frames]
        with tempfile.TemporaryDirectory() as tmp:
            size = video.write(images, Path(tmp) / "v.gif", args.fps)
        print(f"  overlay and GIF of {len(images)} frames ({len(images) / args.fps:.1f} s): "
              f"{time.perf_counter() - start:.1f} s, {size / 1e6:.2f} MB")
        filmed.close()
    plain.close()


if __name__ == "__main__":
    main()
