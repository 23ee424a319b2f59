"""Videos of rollouts: frames taken inside each 1 s step, what the policy chose drawn on
them, one policy or two side by side, written as a GIF (always) or an MP4 (with
imageio-ffmpeg). Used by `evaluate.py --video`.

A frame comes from LaelapsEnv.frame() (or a step's info["frames"]): the image, the
simulated time, roll/pitch/yaw and the pixels of the four ellipse centres and of the
goal line. `annotate` draws on it: one marker per leg at its ellipse centre, the goal
line (where the CoM counts as at the top: in view once the robot nears it), the step, the
return so far, roll/pitch/yaw, and the policy's name.
"""
import importlib.util
import io
import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from services import folder_contract
from algos.disk import umask
from envs.camera import LEG_COLOURS
from services.cli import UsageError

FORMATS = (".gif", ".mp4")
MP4_PACKAGE = "imageio-ffmpeg"
MARKER = 5                       # px, the radius of a centre's marker
GOAL_COLOUR = (148, 0, 211)      # violet: no leg's colour, and seen over sky, floor and ramp


def check_path(path):
    """UsageError unless `path` names a format this machine can write: before any rollout."""
    suffix = str(path)[-4:].lower()
    if suffix not in FORMATS:
        raise UsageError(f"--video {path}: name the file .gif, or .mp4 (with {MP4_PACKAGE})")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise UsageError(f"--video {path}: writing MP4 needs the optional package "
                         f"{MP4_PACKAGE} (pip install {MP4_PACKAGE}); a .gif needs nothing")


def annotate(frame, step, ret, label=None, speed=1.0):
    """The frame as a PIL image with the overlay: the ellipse centres, the step number, the
    return so far, roll/pitch/yaw, and `label` (the policy); "0.5x" when slowed down."""
    image = Image.fromarray(frame["rgb"])
    draw = ImageDraw.Draw(image)
    if "goal_px" in frame:                 # the goal line, where the CoM counts as at the top
        (col, row), (_, top) = frame["goal_px"]
        draw.line([(col, row), (col, top)], fill=GOAL_COLOUR, width=3)
        draw.text((col + 4, top), "goal", fill=GOAL_COLOUR)
    for (col, row), colour in zip(frame["centres_px"], LEG_COLOURS):
        draw.ellipse([col - MARKER, row - MARKER, col + MARKER, row + MARKER],
                     outline=colour, width=2)
    roll, pitch, yaw = frame["rpy"]
    lines = [f"step {step}   t {frame['t']:5.2f} s   return {ret:6.3f}",
             f"roll {roll:+.3f}  pitch {pitch:+.3f}  yaw {yaw:+.3f} rad"]
    if label:
        lines.insert(0, label)
    if speed != 1.0:
        lines.append(f"{speed:g}x speed")
    _text(draw, (8, 6), "\n".join(lines))
    _text(draw, (8, image.height - 18), "circles: ellipse centres, LF red, RF blue, LH orange, "
                                        "RH green; violet line: the goal")
    return image


def _text(draw, xy, text):
    """Black text on a white box, readable over the sky, the floor and the ramp alike."""
    left, top, right, bottom = draw.multiline_textbbox(xy, text, spacing=3)
    draw.rectangle([left - 3, top - 3, right + 3, bottom + 3], fill=(255, 255, 255))
    draw.multiline_text(xy, text, fill=(0, 0, 0), spacing=3)


class Recorder:
    """One episode's annotated frames, collected step by step: call it with each step's
    info (algos.core.episode's each_step), in which a LaelapsEnv made with frame_every puts
    the frames taken inside the step."""

    def __init__(self, label=None, speed=1.0):
        self.label, self.speed = label, speed
        self.frames, self.times, self.step, self.ret = [], [], 0, 0.0

    def __call__(self, info):
        self.step += 1
        # The step's last frame shows the return with its reward; a step that ended
        # before its first frame was due (a fall within 1/fps s) has none.
        frames, before = info["frames"], self.ret
        self.times += [f["t"] for f in frames]
        self.ret += info["reward_forward"] + info["reward_drift"]
        self.frames += [annotate(f, self.step, self.ret if k == len(frames) - 1 else before,
                                 self.label, self.speed) for k, f in enumerate(frames)]

    def rate(self, asked):
        """Frames per simulated second as taken: a whole number of physics ticks apart, so
        `asked` (--fps) rounded to the tick (30 asked is 30.77 at 2.5 ms ticks)."""
        return 1.0 / np.median(np.diff(self.times)) if len(self.times) > 1 else asked


def side_by_side(left, right):
    """Two lists of frames as one, each image beside the other; the shorter episode holds
    its last frame (it has ended) until the longer one ends."""
    n = max(len(left), len(right))
    left, right = (frames + frames[-1:] * (n - len(frames)) for frames in (left, right))
    joined = []
    for a, b in zip(left, right):
        image = Image.new("RGB", (a.width + b.width, max(a.height, b.height)), "white")
        image.paste(a, (0, 0))
        image.paste(b, (a.width, 0))
        joined.append(image)
    return joined


def write(frames, path, fps, speed=1.0):
    """Write the frames, taken `fps` per simulated second, to play at `speed` times real
    time: a GIF, or an MP4 through imageio-ffmpeg. Written atomically (never half a file).
    Returns the size in bytes."""
    rate = fps * speed                            # frames per second of playback
    if str(path).lower().endswith(".mp4"):
        return _write_mp4(frames, path, rate)
    # One palette for the whole film (the first frame's), so that the background does not
    # flicker and unchanged pixels compress; GIF delays are in 1/100 s.
    palette = frames[0].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    gif = io.BytesIO()
    images[0].save(gif, format="GIF", save_all=True, append_images=images[1:], loop=0,
                   duration=max(20, round(1000 / rate / 10) * 10), optimize=False)
    folder_contract.write_atomically(path, gif.getvalue())
    return len(gif.getvalue())


def _write_mp4(frames, path, rate):
    import imageio_ffmpeg                         # optional: check_path tested it is there
    width, height = frames[0].size
    width, height = width - width % 2, height - height % 2       # H.264 wants even sizes
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".mp4")   # the whole file, or none
    os.close(fd)
    os.chmod(tmp, 0o666 & ~umask())
    try:
        writer = imageio_ffmpeg.write_frames(tmp, (width, height), fps=rate, macro_block_size=1)
        writer.send(None)                         # start the generator
        for frame in frames:
            writer.send(np.ascontiguousarray(np.asarray(frame)[:height, :width]))
        writer.close()
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path.stat().st_size
