"""Videos (services/video.py, LaelapsEnv's cameras): frames inside the step that leave the episode as
it is, a frame rate that agrees with gymnasium's, overlays where the centres are, side by
side, MP4 only where it can be written. No display is needed."""
import sys
import time
import types

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import envs  # noqa: F401  (registers the ids)
import evaluate
from services import video
from envs import camera
from envs.baselines import yaw_feedback

POLICIES = "docs/results/policies"


def episode(env, seed=100, steps=3):
    """(observations, rewards, CoMs, frames) of the first `steps` steps of yaw_feedback."""
    obs, _ = env.reset(seed=seed)
    out = ([obs], [], [], [])
    for _ in range(steps):
        obs, r, terminated, truncated, info = env.step(yaw_feedback(obs))
        out[0].append(obs), out[1].append(r), out[2].append(info["com"])
        out[3].extend(info.get("frames", []))
        if terminated or truncated:
            break
    env.close()
    return out


def test_filming_inside_the_step_leaves_the_episode_bit_for_bit():
    plain = episode(gym.make("Laelaps-Ramp10-v0"))
    filmed = episode(gym.make("Laelaps-Ramp10-v0", render_mode="rgb_array", frame_every=0.04))
    for a, b in zip(plain[:3], filmed[:3]):
        assert np.array_equal(np.array(a), np.array(b)), (
            "taking frames inside the step changed the episode: a camera image only reads "
            "the physics state, and the frames' callbacks must not move the termination "
            "checks or the control ticks")
    # 25 frames per simulated second, at the step's ticks: 0.04, 0.08, ..., 1.0 s, ...
    times = np.array([f["t"] for f in filmed[3]])
    assert len(times) == 25 * len(filmed[1])
    np.testing.assert_allclose(np.diff(times), 0.04, atol=1e-9)
    assert filmed[3][0]["rgb"].shape == (360, 640, 3)


def test_render_fps_is_one_frame_per_step_as_gymnasium_plays_render():
    # RecordVideo (and any player of one render() per step) reads metadata["render_fps"]:
    # one step is action_duration s of simulated time, so real time is 1 / action_duration.
    env = gym.make("Laelaps-Ramp10-v0", render_mode="rgb_array")
    assert env.metadata["render_fps"] == 1.0
    env.reset(seed=0)
    assert env.render().shape == (360, 640, 3)
    env.close()
    half = gym.make("Laelaps-Ramp10-v0", render_mode="rgb_array", action_duration=0.5)
    assert half.metadata["render_fps"] == 2.0
    half.close()


def test_the_side_camera_looks_at_the_trunk_and_projects_points_where_they_are():
    env = gym.make("Laelaps-Ramp10-v0", render_mode="rgb_array")
    env.reset(seed=0)
    robot = env.unwrapped.robot
    base, _ = robot.base_pose()
    view, proj = camera.matrices("side", base, (640, 360), robot.client)
    # The point it aims at lands in the middle; a point 0.1 m higher, above it.
    (col, row), (_, row_up) = camera.project([base, base + (0, 0, 0.1)], view, proj, (640, 360))
    assert (col, row) == pytest.approx((320, 180), abs=0.5)
    assert row_up < row - 10
    # The ellipse centres lie below the hips, in the image too (rows count downwards).
    frame = env.unwrapped.frame()
    assert np.all(frame["centres_px"][:, 1] > row)
    # The goal line stands ahead, to the right of the trunk (out of view at the start,
    # 3.2 m ahead), its top above its foot.
    (goal_col, foot), (_, top) = frame["goal_px"]
    assert goal_col > col + 100 and top < foot
    env.close()


def test_the_overlay_draws_each_leg_s_centre_and_the_numbers():
    rgb = np.full((360, 640, 3), 255, np.uint8)
    frame = {"rgb": rgb, "t": 1.5, "rpy": np.array([0.01, -0.02, 0.03]),
             "centres_px": np.array([[100.0, 200], [200, 200], [300, 200], [400, 200]])}
    image = np.asarray(video.annotate(frame, step=2, ret=0.5, label="neutral"))
    for (col, row), colour in zip(frame["centres_px"], video.LEG_COLOURS):
        ring = image[int(row), int(col) - video.MARKER: int(col) + video.MARKER + 1]
        assert any(tuple(px) == colour for px in ring)
    assert (image[:50, :300] < 128).any()            # the text, at the top left
    # The goal line, from its foot up, in its own colour.
    frame["goal_px"] = np.array([[500.0, 300], [500, 150]])
    image = np.asarray(video.annotate(frame, step=2, ret=0.5))
    assert all(tuple(image[row, 500]) == video.GOAL_COLOUR for row in (160, 220, 290))


def test_a_step_that_ends_before_its_first_frame_adds_its_reward_and_no_frame():
    frame = {"rgb": np.zeros((36, 64, 3), np.uint8), "t": 0.5, "rpy": np.zeros(3),
             "centres_px": np.zeros((4, 2))}
    recorder = video.Recorder()
    recorder({"frames": [frame, frame], "reward_forward": 0.3, "reward_drift": -0.1})
    recorder({"frames": [], "reward_forward": 0.1, "reward_drift": 0.0})     # fell at once
    assert len(recorder.frames) == 2 and recorder.step == 2
    assert recorder.ret == pytest.approx(0.3)


def test_the_video_plays_at_the_rate_its_frames_were_taken():
    # --fps 30 asks for a frame every 13.3 ticks of 2.5 ms; they come every 13 (30.77 per
    # simulated second), and a GIF played at 30 would run 2.5 % slow.
    recorder = video.Recorder()
    frame = {"rgb": np.zeros((36, 64, 3), np.uint8), "rpy": np.zeros(3), "centres_px": np.zeros((4, 2))}
    recorder({"frames": [{**frame, "t": 13 * 0.0025 * k} for k in (1, 2, 3)],
              "reward_forward": 0.0, "reward_drift": 0.0})
    assert recorder.rate(30.0) == pytest.approx(1 / (13 * 0.0025))
    assert video.Recorder().rate(30.0) == 30.0


def test_side_by_side_holds_both_episodes_and_the_shorter_one_waits():
    a = [Image.new("RGB", (4, 3), (255, 0, 0))] * 2
    b = [Image.new("RGB", (4, 3), (0, 0, 255))] * 5
    both = video.side_by_side(a, b)
    assert len(both) == 5 and both[0].size == (8, 3)
    assert both[-1].getpixel((0, 0)) == (255, 0, 0) and both[-1].getpixel((7, 0)) == (0, 0, 255)


def test_two_policies_side_by_side_in_one_gif(tmp_path, capsys):
    gif = tmp_path / "both.gif"
    code = evaluate.main([f"{POLICIES}/ppo-s0.pt", f"{POLICIES}/sac-s0.pt", "--episodes", "1",
                          "--video", str(gif), "--fps", "2", "--speed", "0.5"])
    out = capsys.readouterr().out
    assert code == 0, out
    image = Image.open(gif)
    assert image.size == (1280, 360) and image.n_frames > 2
    # Slow motion: 2 frames per simulated second at half speed, 1 s of playback each.
    assert image.info["duration"] == 1000
    assert "ppo-s0.pt" in out and "sac-s0.pt" in out and "played at 0.5x" in out


def test_mp4_without_its_package_is_one_line_before_any_rollout(tmp_path, capsys, monkeypatch):
    real = video.importlib.util.find_spec
    monkeypatch.setattr(video.importlib.util, "find_spec",
                        lambda name: None if name == "imageio_ffmpeg" else real(name))
    code = evaluate.main(["--policy", "neutral", "--video", str(tmp_path / "v.mp4")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "pip install imageio-ffmpeg" in err and not (tmp_path / "v.mp4").exists()


def test_mp4_goes_through_imageio_ffmpeg_whole_or_not_at_all(tmp_path, monkeypatch):
    got = {}

    def write_frames(path, size, fps, macro_block_size):
        got.update(size=size, fps=fps, frames=[])
        while (frame := (yield)) is not None:
            got["frames"].append(frame.shape)
            open(path, "ab").write(b"x")
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", types.SimpleNamespace(
        write_frames=write_frames))
    frames = [Image.new("RGB", (641, 361))] * 3
    size = video.write(frames, tmp_path / "v.mp4", fps=25, speed=0.5)
    assert got["size"] == (640, 360) and got["fps"] == 12.5   # even sizes for H.264
    assert got["frames"] == [(360, 640, 3)] * 3 and size == 3
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]   # no temporary file left


def test_the_window_runs_in_real_time_and_the_episode_stays_the_same():
    paced = gym.make("Laelaps-Ramp10-v0")
    paced.unwrapped.real_time = True                  # what render_mode="human" sets
    start = time.perf_counter()
    slow = episode(paced, steps=1)
    assert time.perf_counter() - start >= 1.0         # one step: 1 s of simulated time
    fast = episode(gym.make("Laelaps-Ramp10-v0"), steps=1)
    assert np.array_equal(np.array(slow[0]), np.array(fast[0]))
