"""The animation: one frame per ``speed / fps`` simulated seconds and one at the end,
frames that move, the size asked for, side-by-side panels, and clear refusals (no
robots, MP4 without ffmpeg, absurd speeds)."""
import json

import numpy as np
import pytest
from PIL import Image, ImageChops

from orchestrator.analysis import plots
from orchestrator.analysis.animate import (MAX_FRAMES, animate_runs, ffmpeg_available,
                                           frame_times)
from orchestrator.errors import OrchestratorError

from conftest import run_cli
from test_plots import other_format, run_dir, third_party  # noqa: F401 - shared fixtures


def frames(path):
    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            out.append(im.convert("RGB"))
        return out


def test_frame_times_step_by_speed_over_fps_and_end_at_the_end():
    t = frame_times(0.0, 40.0, speed=10.0, fps=4.0)
    assert np.diff(t) == pytest.approx(2.5) and t[0] == 0.0 and t[-1] == 40.0
    t = frame_times(0.0, 41.0, speed=10.0, fps=1.0)
    assert list(t) == [0.0, 10.0, 20.0, 30.0, 40.0, 41.0]


@pytest.mark.parametrize("speed,fps,message", [(0, 10, "--speed 0"), (-1, 10, "--speed -1"),
                                               (10, 0, "--fps 0"), (1e-6, 10, "frames")])
def test_absurd_speeds_are_refused(speed, fps, message):
    with pytest.raises(OrchestratorError, match=message):
        frame_times(0.0, 160.0, speed, fps)


def test_gif_of_a_run_moves(capsys, run_dir, tmp_path):
    out = tmp_path / "a.gif"
    code, printed, _ = run_cli(capsys, "animate", run_dir, "--out", out, "--speed", "8",
                               "--fps", "2")
    assert code == 0 and printed.strip() == str(out)
    fr = frames(out)
    assert len(fr) == len(frame_times(0.0, 40.0, 8.0, 2.0)) == 11
    assert fr[0].size[0] > 300 and fr[0].size[1] > 250
    assert all(f.size == fr[0].size for f in fr)
    # consecutive frames differ (robots move, the clock runs), and every frame is drawn
    for a, b in zip(fr, fr[1:]):
        assert ImageChops.difference(a, b).getbbox() is not None
    for f in fr:
        assert len(f.getcolors(maxcolors=1 << 16)) > 8
    with Image.open(out) as im:
        assert im.info.get("duration") == 500          # ms per frame at 2 fps


def test_animate_reads_a_parquet_or_npz_run_folder(capsys, other_format):
    fmt, out, _ = other_format
    gif = out.parent / "a.gif"
    code, printed, err = run_cli(capsys, "animate", out, "--out", gif, "--speed", "6",
                                 "--fps", "1")
    assert code == 0, err
    assert printed.strip() == str(gif)
    assert len(frames(gif)) == len(frame_times(0.0, 6.0, 6.0, 1.0)) == 2


def test_two_runs_side_by_side_share_the_clock(run_dir, tmp_path):
    run = plots.load_run(run_dir)
    short = plots.RunData({k: v[:2001] for k, v in run.columns.items()}, run.formation,
                          label="SBSMC", stop=40.0)
    out = animate_runs([short, run], tmp_path / "two.gif", speed=20.0, fps=1.0)
    fr = frames(out)
    assert len(fr) == 3                                 # t = 0, 20, 40
    single = frames(animate_runs([run], tmp_path / "one.gif", speed=20.0, fps=1.0))
    assert fr[0].size[0] > 1.6 * single[0].size[0]      # two panels
    # the short run (10 s) stands still after its end: its half stops changing
    w = fr[0].size[0]
    left = [f.crop((0, 40, w // 2 - 20, f.size[1])) for f in fr]
    assert ImageChops.difference(left[0], left[1]).getbbox() is not None
    assert ImageChops.difference(left[1], left[2]).getbbox() is None
    right = [f.crop((w // 2 + 20, 40, w, f.size[1])) for f in fr]
    assert ImageChops.difference(right[1], right[2]).getbbox() is not None


def test_default_output_is_animation_gif_in_the_run_folder(capsys, run_dir):
    code, printed, _ = run_cli(capsys, "animate", run_dir, "--speed", "40", "--fps", "1")
    assert code == 0 and printed.strip() == str(run_dir / "animation.gif")
    assert len(frames(run_dir / "animation.gif")) == 2


def test_a_network_without_robots_is_not_animated_and_says_why(capsys, third_party):
    code, _, err = run_cli(capsys, "animate", third_party)
    assert code == 2
    assert "no robots" in err and "use formation-cosim plot" in err
    assert err.count("\n") == 1


@pytest.mark.skipif(ffmpeg_available(), reason="ffmpeg is installed here")
def test_mp4_without_ffmpeg_is_one_clear_line(capsys, run_dir, tmp_path):
    code, _, err = run_cli(capsys, "animate", run_dir, "--out", tmp_path / "a.mp4")
    assert code == 2 and "MP4 needs ffmpeg, which is not installed" in err
    assert not (tmp_path / "a.mp4").exists()


def test_other_suffixes_are_refused(capsys, run_dir, tmp_path):
    code, _, err = run_cli(capsys, "animate", run_dir, "--out", tmp_path / "a.avi")
    assert code == 2 and "must end in .gif or .mp4" in err


def test_frame_budget_is_bounded():
    assert len(frame_times(0.0, 160.0, 10.0, 10.0)) == 161 < MAX_FRAMES
