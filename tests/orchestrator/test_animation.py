"""`quadcosim animate`: the frames, their number and size, what each shows, the refusals."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from quadcosim.orchestrator.cli.commands import run_command
from quadcosim.orchestrator.studies import animation
from quadcosim.orchestrator.studies.animation import (
    AnimationError,
    FlightAnimation,
    Settings,
    animate,
    settings_from,
    vehicle_at,
)
from quadcosim.orchestrator.studies.plots import load_runs
from tests.orchestrator.short_runs import COMPLETED, FAILED, make_runs

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def flights(fmu_dir, tmp_path_factory) -> dict[str, Path]:
    return make_runs(fmu_dir, tmp_path_factory.mktemp("flights"))


def quadcosim(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def in_process(capsys, *args) -> tuple[int, str]:
    """The exit code and stderr of `quadcosim ARGS`, run in this process (no FMU is loaded:
    the command ends here as it would in its own)."""
    code = run_command([str(a) for a in args])
    return code, capsys.readouterr().err


def test_the_gif_has_fps_times_duration_frames_of_the_size_asked(flights, tmp_path):
    seen = []
    out = animate(list(flights.values()), tmp_path / "flight.gif",
                  Settings(fps=5, duration=2.0, size=(320, 240)),
                  progress=lambda frame, frames: seen.append((frame, frames)))
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.size == (320, 240) and gif.n_frames == 10
        assert gif.info["duration"] == 200 and gif.info["loop"] == 0  # 5 fps, looping
        frames = []
        for k in (0, 9):
            gif.seek(k)
            frames.append(np.asarray(gif.convert("RGB"), dtype=int))
    assert seen == [(k, 10) for k in range(10)]  # progress before every frame
    assert np.abs(frames[0] - frames[1]).sum() > 0  # the vehicles moved


def test_the_default_size_is_a_panel_per_run_and_the_options_are_bounded():
    assert Settings().frames == round(animation.FPS * animation.DURATION)
    assert animation.check(Settings(), 2) == (2 * animation.PANEL[0], animation.PANEL[1])
    assert animation.check(Settings(size=(641, 361)), 1) == (640, 360)  # even, for H.264
    for settings, message in (
            (Settings(fps=0), "--fps 0: give 1 to 60"),
            (Settings(duration=-1), "--duration -1: give a positive"),
            (Settings(fps=60, duration=60), "is 3600 frames; at most 1800"),
            (Settings(size=(100, 5000)), "--size 100x5000: give 160 to 1920 px wide"),
            (Settings(fps=60, duration=29, size=(1920, 1080)), "too many to hold")):
        with pytest.raises(AnimationError, match=message):
            animation.check(settings, 1)
    with pytest.raises(AnimationError, match="give WIDTHxHEIGHT in pixels"):
        settings_from({"size": "wide"})
    assert settings_from({"fps": 20.0, "size": "640x360", "overlay": True}) == Settings(
        fps=20.0, size=(640, 360), overlay=True)


def test_the_cli_states_the_animation_modules_defaults(capsys):
    with pytest.raises(SystemExit) as exit_:
        run_command(["animate", "--help"])
    out = capsys.readouterr().out
    assert exit_.value.code == 0 and "examples:" in out
    text = " ".join(out.split())
    assert f"1 to 60 (default {animation.FPS:g})" in text
    assert f"(default {animation.DURATION:g}; at most {animation.MAX_FRAMES} frames" in text
    assert f"default {animation.PANEL[0]}x{animation.PANEL[1]} per run" in text
    assert f"at most {animation.MAX_SIZE[0]}x{animation.MAX_SIZE[1]}" in text


def test_a_vehicle_has_its_rotors_on_its_arms_and_its_thrust_along_its_z_axis():
    position = np.array([1.0, 2.0, 3.0])
    hubs, tips = vehicle_at(position, np.zeros(3), 0.5, np.array([1.0, 1.0, 2.0, 0.0]))
    assert hubs - position == pytest.approx(np.array(
        [[0.5, 0, 0], [0, 0.5, 0], [-0.5, 0, 0], [0, -0.5, 0]]))
    assert tips - hubs == pytest.approx(np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 1.0],
                                                  [0, 0, 0]]))
    # Rolled by +90 deg (ZYX: R = Rx(phi)): the body's z axis points along world -y, its y
    # arm along world +z.
    hubs, tips = vehicle_at(position, np.array([math.pi / 2, 0, 0]), 0.5, np.ones(4))
    assert tips[0] - hubs[0] == pytest.approx([0, -0.5, 0], abs=1e-12)
    assert hubs[1] - position == pytest.approx([0, 0, 0.5], abs=1e-12)


def test_a_frame_shows_the_pulses_while_they_act_the_time_and_where_a_run_stopped(flights):
    runs = load_runs(flights)
    assert animation.frame_times(runs, Settings(fps=2, duration=2, start=1, end=4)) == (
        pytest.approx([1.0, 2.0, 3.0, 4.0]))  # fps x duration frames, evenly over the span
    assert animation.frame_times(runs, Settings(fps=2, duration=1))[-1] == 12.0  # the end
    times = np.linspace(0.0, 12.0, 121)  # a frame every 0.1 s: a pulse holds 4 of them
    movie = FlightAnimation(runs, times, (480, 320), overlay=False)
    by_label = {flight.label: flight for flight in movie.flights}
    try:
        movie.draw(5)  # 0.5 s: no pulse yet
        assert movie.pulse_arrows == [] and movie.clock.get_text() == "t =   0.50 s"
        assert by_label[FAILED].status.get_text() == ""
        movie.draw(21)  # 2.1 s: both pushed at 2 s, IDA-PBC by 10 N along +X
        texts = [a.get_text() for a in movie.pulse_arrows if hasattr(a, "get_text")]
        assert "+X 10 N\n" in texts and "+X 1e+09 N\n" in texts
        assert by_label[FAILED].status.get_text() == "backstepping failed at t = 2 s"
        movie.draw(40)  # 4 s: the pulses are over, the failed run stays where it stopped
        assert movie.pulse_arrows == []
        failed_hubs = np.array(by_label[FAILED].hubs.get_data_3d())
        (x_low, x_high), (y_low, y_high), (z_low, z_high) = movie.limits
        assert (failed_hubs[0] >= x_low - 1).all() and (failed_hubs[0] <= x_high + 1).all()
        # The trail reaches back 2 s (at least), not to the start.
        trail_x = by_label[COMPLETED].trail.get_data_3d()[0]
        assert 150 <= len(trail_x) <= 210  # rows every 10 ms over 2 s
        movie.draw(111)  # 11.1 s: IDA-PBC pushed along +Y
        texts = [a.get_text() for a in movie.pulse_arrows if hasattr(a, "get_text")]
        assert texts == ["+Y 10 N\n"]
    finally:
        import matplotlib.pyplot as plt

        plt.close(movie.figure)


def test_an_mp4_without_ffmpeg_on_the_path_is_refused_with_exit_2(flights, tmp_path, capsys,
                                                                  monkeypatch):
    bare = tmp_path / "bin"  # a PATH that holds no ffmpeg
    bare.mkdir()
    monkeypatch.setenv("PATH", str(bare))
    code, err = in_process(capsys, "animate", *flights.values(), "-o", tmp_path / "flight.mp4")
    assert code == 2 and "Traceback" not in err
    assert err.startswith(f"error: -o {tmp_path / 'flight.mp4'}: an MP4 needs ffmpeg, which is "
                          "not on the PATH")
    assert not (tmp_path / "flight.mp4").exists()


@pytest.mark.parametrize("args, message", [
    (["{run}", "-o", "{tmp}/flight.png"], "name the animation <name>.gif (Pillow) or "
                                          "<name>.mp4"),
    (["{tmp}", "-o", "{tmp}/flight.gif"], "{tmp} holds no results.csv, nor do its subfolders"),
    (["{run}", "{run}", "-o", "{tmp}/flight.gif"], "given more than once"),
    (["{run}", "-o", "{tmp}/nowhere/flight.gif"], "the folder {tmp}/nowhere does not exist"),
    (["{run}", "-o", "{tmp}/flight.gif", "--start", "20"], "--start 20 / --end 12: give 0 <= "
                                                           "start < end <= 12 s"),
])
def test_the_cli_refuses_what_it_cannot_animate(flights, tmp_path, capsys, args, message):
    names = {"run": flights[COMPLETED], "tmp": tmp_path}
    code, err = in_process(capsys, "animate", *(a.format(**names) for a in args))
    assert code == 2 and "Traceback" not in err
    assert err.startswith("error: ") and message.format(**names) in err
    assert not list(tmp_path.glob("flight.*"))


def test_the_cli_writes_the_gif_with_a_line_when_it_starts(flights, tmp_path):
    study = flights[COMPLETED].parent  # a folder of runs, as `quadcosim study` writes: both
    assert animation.run_labels([study]) == flights
    result = quadcosim("animate", study, "-o", tmp_path / "flight.gif", "--fps", "4",
                       "--duration", "1", "--overlay")
    assert result.returncode == 0, result.stderr
    assert result.stderr == "rendering 4 frames\n"  # not a terminal: no frame counter
    assert result.stdout == f"wrote {tmp_path / 'flight.gif'}\n"
    with Image.open(tmp_path / "flight.gif") as gif:
        assert gif.n_frames == 4 and gif.size == animation.PANEL  # one view: overlaid


def test_an_mp4_pipes_every_frame_to_ffmpeg(flights, tmp_path, monkeypatch):
    # A stand-in ffmpeg that keeps what it is given: the raw RGBA frames, in its last
    # argument, the output file (no ffmpeg on this machine to encode them).
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    fake = bin_dir / "ffmpeg"
    fake.write_text('#!/bin/sh\nfor last; do :; done\necho "$@" > "$last.args"\n'
                    'cat > "$last"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}:/usr/bin:/bin")
    out = animate(list(flights.values()), tmp_path / "flight.mp4",
                  Settings(fps=4, duration=1.5, size=(321, 200)))
    assert out.stat().st_size == 6 * 320 * 200 * 4  # 6 frames of 320 x 200 RGBA
    args = (tmp_path / "flight.mp4.args").read_text().split()
    assert args[args.index("-s") + 1] == "320x200" and args[args.index("-pix_fmt") + 1] == "rgba"
    assert args[args.index("-framerate") + 1] == "4"


def test_the_progress_is_a_line_and_on_a_terminal_a_frame_counter(capsys):
    for on_terminal in (False, True):
        progress = animation.printed_progress(on_terminal)
        for frame in range(4):
            progress(frame, 4)
        err = capsys.readouterr().err
        counter = "\r  frame 1/4 (25 %)\r  frame 2/4 (50 %)\r  frame 3/4 (75 %)\r  frame 4/4 " \
                  "(100 %)\n"
        assert err == "rendering 4 frames\n" + (counter if on_terminal else "")
