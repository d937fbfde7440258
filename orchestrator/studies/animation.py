"""The flight animation of earlier runs (`quadcosim animate`): each vehicle flying its path in
3-D from its results.csv, the laws side by side (or overlaid), as a GIF (Pillow) or an MP4
(ffmpeg).

Each frame shows the reference path (dashed), the vehicle at that instant (its two arms, a disc
per rotor and each rotor's thrust as an arrow along the body's z axis, the length of an arm at
hover), a trail of where it flew just before, the time, and a force pulse as a red arrow at the
vehicle while it acts (held for a few frames, or a pulse of 0.1 s would fall between them). A
run that stopped early stays where it stopped, marked so. The frames sample the runs' time range
evenly: `fps` x `duration` of them, bounded (MAX_FRAMES, MAX_SIZE, MAX_PIXEL_FRAMES) so that no
option can fill the memory or the disk.
"""

import math
import shutil
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from PIL import Image  # noqa: E402

from quadcosim.errors import SetupError  # noqa: E402
from quadcosim.orchestrator.studies.metrics import hover_omega2  # noqa: E402
from quadcosim.orchestrator.studies.plots import (  # noqa: E402
    REFERENCE_STYLES,
    STOPPED_COLOUR,
    Pulse,
    Runs,
    load_runs,
    references,
    same_reference,
    space_limits,
)
from quadcosim.orchestrator.studies.run_folder import study_runs  # noqa: E402

FPS = 15.0
DURATION = 10.0  # s of playback
MAX_FRAMES = 1800
MAX_SIZE = (1920, 1080)  # px
MIN_SIZE = 160  # px, either side
MAX_PIXEL_FRAMES = 4e8  # frames x width x height: the frames a GIF holds until it is written
PANEL = (480, 500)  # px per run side by side, the default size
MAX_PANELS = 4
DPI = 100
TRAIL = 0.1  # of the animated time span: how far back the trail reaches (at least 2 s)
PULSE_HOLD_FRAMES = 4  # a pulse's arrow stays this many frames at least, to be seen
ARM = 0.332  # m: the paper plant's arm length, when a run's summary does not give it
MIN_ARM = 0.03  # of the view's largest span: a vehicle drawn smaller would be a dot
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}


class AnimationError(SetupError):
    """What was asked of the animation cannot be made: a format, an option out of range, an
    MP4 without ffmpeg, a run folder without results (exit 2)."""


@dataclass(frozen=True)
class Settings:
    """How the animation is made.

    Parameters
    ----------
    fps : float
        Frames per second of playback.
    duration : float
        Seconds of playback; the frames are `fps` x `duration`.
    size : tuple of int, optional
        (width, height) in pixels; default PANEL per panel side by side.
    start, end : float, optional
        The simulated time span to animate; default the runs' whole.
    overlay : bool
        All runs in one 3-D view instead of one view each.
    """

    fps: float = FPS
    duration: float = DURATION
    size: tuple[int, int] | None = None
    start: float | None = None
    end: float | None = None
    overlay: bool = False

    @property
    def frames(self) -> int:
        return max(2, round(self.fps * self.duration))


def settings_from(options: Mapping[str, object]) -> Settings:
    """The Settings of `quadcosim animate`'s options (fps, duration, size as WIDTHxHEIGHT,
    start, end: None for the default; overlay).

    Raises
    ------
    AnimationError
        When the size is not WIDTHxHEIGHT.
    """
    given = {name: options.get(name) for name in ("fps", "duration", "start", "end")}
    if options.get("size") is not None:
        given["size"] = parse_size(str(options["size"]))
    return Settings(overlay=bool(options.get("overlay")),
                    **{name: value for name, value in given.items() if value is not None})


def printed_progress(on_terminal: bool) -> Callable[[int, int], None]:
    """A progress callback for `animate`: a line when the rendering starts and, on a terminal,
    a frame counter with its percentage, rewritten in place."""
    def progress(frame: int, frames: int) -> None:
        if frame == 0:
            print(f"rendering {frames} frames", file=sys.stderr, flush=True)
        if on_terminal:
            done = frame + 1
            print(f"\r  frame {done}/{frames} ({100 * done // frames} %)", file=sys.stderr,
                  end="\n" if done == frames else "", flush=True)
    return progress


def parse_size(text: str) -> tuple[int, int]:
    """'960x540' -> (960, 540).

    Raises
    ------
    AnimationError
        When `text` is not WIDTHxHEIGHT in whole pixels.
    """
    width, sep, height = text.lower().partition("x")
    try:
        if not sep:
            raise ValueError
        return int(width), int(height)
    except ValueError:
        raise AnimationError(f"--size {text!r}: give WIDTHxHEIGHT in pixels, e.g. 960x500") \
            from None


def writer_for(output: Path) -> str:
    """The matplotlib writer for `output`: 'pillow' for .gif, 'ffmpeg' for .mp4.

    Raises
    ------
    AnimationError
        For another suffix, or an .mp4 when ffmpeg is not on the PATH.
    """
    suffix = Path(output).suffix.lower()
    if suffix not in FORMATS:
        raise AnimationError(f"-o {output}: name the animation <name>.gif (Pillow) or "
                             "<name>.mp4 (ffmpeg)")
    if suffix == ".mp4" and shutil.which(matplotlib.rcParams["animation.ffmpeg_path"]) is None:
        raise AnimationError(f"-o {output}: an MP4 needs ffmpeg, which is not on the PATH; "
                             "install it (e.g. apt-get install ffmpeg) or write a .gif")
    return FORMATS[suffix]


def check(settings: Settings, panels: int) -> tuple[int, int]:
    """The frame size in pixels for `settings` and that many panels.

    Raises
    ------
    AnimationError
        When an option is out of its range (each message names the option and the range).
    """
    if not (math.isfinite(settings.fps) and 1 <= settings.fps <= 60):
        raise AnimationError(f"--fps {settings.fps:g}: give 1 to 60 frames per second")
    if not (math.isfinite(settings.duration) and settings.duration > 0):
        raise AnimationError(f"--duration {settings.duration:g}: give a positive playback time "
                             "in seconds")
    if settings.frames > MAX_FRAMES:
        raise AnimationError(f"--fps {settings.fps:g} x --duration {settings.duration:g} is "
                             f"{settings.frames} frames; at most {MAX_FRAMES}")
    width, height = settings.size or (min(PANEL[0] * panels, MAX_SIZE[0]), PANEL[1])
    if not (MIN_SIZE <= width <= MAX_SIZE[0] and MIN_SIZE <= height <= MAX_SIZE[1]):
        raise AnimationError(f"--size {width}x{height}: give {MIN_SIZE} to {MAX_SIZE[0]} px "
                             f"wide and {MIN_SIZE} to {MAX_SIZE[1]} px high")
    width, height = width - width % 2, height - height % 2  # H.264 takes even sizes only
    if settings.frames * width * height > MAX_PIXEL_FRAMES:
        raise AnimationError(f"{settings.frames} frames of {width}x{height} px are too many to "
                             "hold; lower --fps, --duration or --size")
    return width, height


def run_labels(folders: Sequence[Path]) -> dict[str, Path]:
    """{label: folder}: each folder's name, or its path where two share a name; a study
    folder stands for its runs (study_runs).

    Raises
    ------
    AnimationError
        When a folder is given twice or holds no results.csv.
    """
    folders = [run for folder in folders for run in study_runs(folder)]
    resolved = [Path(f).resolve() for f in folders]
    twice = sorted({str(f) for f, r in zip(folders, resolved) if resolved.count(r) > 1})
    if twice:
        raise AnimationError(f"{', '.join(twice)} given more than once; give each run once")
    for folder in folders:
        if not (Path(folder) / "results.csv").is_file():
            raise AnimationError(f"{folder} holds no results.csv, nor do its subfolders (give "
                                 "a folder written by quadcosim run, or a study's)")
    names = [Path(f).name for f in folders]
    return {(name if names.count(name) == 1 else str(f)): Path(f)
            for name, f in zip(names, folders)}


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi): body axes to world (the plant's ZYX convention)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                     [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                     [-st, ct * sf, ct * cf]])


ROTORS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def vehicle_at(position: np.ndarray, attitude: np.ndarray, arm: float,
               thrust: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotor hubs (4 x 3, world) of a vehicle at `position` with ZYX angles `attitude`,
    rotors 1..4 at +x, +y, -x, -y of the body at `arm`, and the tips of their thrust arrows
    (4 x 3): along the body's z axis, `thrust` (4, in arms) long."""
    r = rotation(*attitude)
    hubs = position + arm * ROTORS @ r.T
    return hubs, hubs + np.outer(thrust * arm, r[:, 2])


@dataclass
class _Flight:
    """One run's frame-by-frame drawing state in a 3-D view."""

    label: str
    data: np.ndarray
    visible: np.ndarray  # the rows it can be drawn at (_visible_rows)
    colour: str
    arm: float
    hover: float | None
    pulses: list[Pulse]
    arms: list
    hubs: object
    trail: object
    status: object


def _visible_rows(d: np.ndarray, limits: list[tuple[float, float]]) -> np.ndarray:
    """The rows whose pose is finite and whose position lies within `limits` (a run thrown
    out of the model's domain stays where it was last seen)."""
    pose = np.array([d[f"plant.{n}"] for n in ("x", "y", "z", "phi", "theta", "psi")])
    keep = np.all(np.isfinite(pose), axis=0)
    for values, (low, high) in zip(pose[:3], limits):
        keep &= (values >= low) & (values <= high)
    return np.flatnonzero(keep)


class FlightAnimation:
    """The figure and its per-frame update for the runs, at the frame instants `times`.

    Parameters
    ----------
    runs : Runs
        As plots.load_runs reads them.
    times : numpy.ndarray
        The simulated instant of each frame.
    size : tuple of int
        (width, height) in pixels.
    overlay : bool
        All runs in one view instead of one view each.
    """

    def __init__(self, runs: Runs, times: np.ndarray, size: tuple[int, int],
                 overlay: bool) -> None:
        self.runs, self.times = runs, times
        labels = list(runs.data)
        groups = [labels] if overlay else [[label] for label in labels]
        self.figure: Figure = plt.figure(figsize=(size[0] / DPI, size[1] / DPI), dpi=DPI)
        self.limits = space_limits(runs)
        span = max(high - low for low, high in self.limits)
        self.trail_span = max(2.0, TRAIL * float(times[-1] - times[0]))
        frame_step = float(times[1] - times[0]) if len(times) > 1 else 0.0
        self.pulse_hold = PULSE_HOLD_FRAMES * frame_step
        self.flights: list[_Flight] = []
        self.pulse_arrows: list = []
        self.axes = []
        for k, group in enumerate(groups):
            ax = self.figure.add_subplot(1, len(groups), k + 1, projection="3d")
            self._stage(ax, group)
            self.axes.append(ax)
            for row, label in enumerate(group):
                # Alone, a stop note goes under the title; overlaid, one a line under the legend.
                note_at = ((0.5, 0.9, "center") if len(group) == 1
                           else (0.03, 0.9 - 0.06 * (len(group) + row), "left"))
                self.flights.append(self._flight(ax, label, span, note_at))
        self.clock = self.figure.text(0.5, 0.02, "", ha="center", fontsize="large",
                                      family="monospace", animated=True)
        self.figure.subplots_adjust(left=0.0, right=0.96, bottom=0.06, top=0.92, wspace=0.06)
        self.background = None

    def draw(self, frame: int) -> None:
        """Render frame `frame` into the figure's canvas: the fixed parts (drawn once, then
        copied) and over them what moves (the only artists drawn again each frame)."""
        canvas = self.figure.canvas
        if self.background is None:
            canvas.draw()
            self.background = canvas.copy_from_bbox(self.figure.bbox)
        self.update(frame)
        canvas.restore_region(self.background)
        for flight in self.flights:
            ax = flight.arms[0].axes
            for artist in (flight.trail, *flight.arms, flight.hubs, flight.status):
                ax.draw_artist(artist)
        for arrow in self.pulse_arrows:
            if hasattr(arrow, "do_3d_projection"):  # a collection: Axes3D.draw projects it
                arrow.do_3d_projection()
            arrow.axes.draw_artist(arrow)
        self.figure.draw_artist(self.clock)

    def _stage(self, ax, group: list[str]) -> None:
        """The view's fixed parts: limits, the reference path, the title."""
        # The longest recording of each reference the group follows: a run that stopped early
        # still shows the whole path the other runs flew.
        for k, (_, d) in enumerate(references(self.runs.data)):
            if any(same_reference(d, self.runs.data[label]) for label in group):
                ax.plot(d["reference.x_ref"], d["reference.y_ref"], d["reference.z_ref"],
                        REFERENCE_STYLES[k % len(REFERENCE_STYLES)], lw=0.7, alpha=0.6)
        (x0, x1), (y0, y1), (z0, z1) = self.limits
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_zlim(z0, z1)
        spans = [x1 - x0, y1 - y0, z1 - z0]
        ax.set_box_aspect([max(s, 0.3 * max(spans)) for s in spans], zoom=0.92)
        ax.set_xlabel("$x$ [m]", labelpad=-6)
        ax.set_ylabel("$y$ [m]", labelpad=-6)
        ax.set_zlabel("$z$ [m]", labelpad=-6)
        ax.tick_params(labelsize="x-small", pad=-2)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # few ticks: their text is most of a frame
            axis.set_major_locator(MaxNLocator(3))
        looks = [self.runs.looks[label] for label in group]
        if len(looks) == 1:
            ax.set_title(looks[0].legend, fontsize="medium", color=looks[0].colour)
        else:  # overlaid: a legend tells the colours apart
            handles = [Line2D([], [], color=look.colour, lw=2.2) for look in looks]
            ax.legend(handles, [look.legend for look in looks], loc="upper left",
                      fontsize="small", frameon=False)

    def _flight(self, ax, label: str, span: float,
                note_at: tuple[float, float, str]) -> _Flight:
        look = self.runs.looks[label]
        plant = self.runs.plants.get(label) or {}
        arm = max(float(plant.get("l", ARM)), MIN_ARM * span)
        arms = [ax.plot([], [], [], color=look.colour, lw=2.2)[0] for _ in range(2)]
        arms += [ax.plot([], [], [], color="0.25", lw=1.0)[0] for _ in range(4)]  # thrust
        hubs = ax.plot([], [], [], "o", color=look.colour, ms=4, mec="k", mew=0.5)[0]
        trail = ax.plot([], [], [], color=look.colour, lw=1.2, alpha=0.8)[0]
        x, y, align = note_at
        status = ax.text2D(x, y, "", transform=ax.transAxes, ha=align, color=STOPPED_COLOUR,
                           fontsize="small")
        for artist in (*arms, hubs, trail, status):
            artist.set_animated(True)
        return _Flight(label, self.runs.data[label],
                       _visible_rows(self.runs.data[label], self.limits), look.colour, arm,
                       hover_omega2(plant),
                       self.runs.run_pulses.get(label, self.runs.pulses), arms, hubs, trail,
                       status)

    def update(self, frame: int) -> None:
        """Draw frame `frame` (matplotlib's FuncAnimation calls this)."""
        t = float(self.times[frame])
        for arrow in self.pulse_arrows:
            arrow.remove()
        self.pulse_arrows = []
        for flight in self.flights:
            self._draw(flight, t)
        self.clock.set_text(f"t = {t:6.2f} s")

    def _draw(self, flight: _Flight, t: float) -> None:
        d, rows = flight.data, flight.visible
        if not rows.size:
            return
        shown = rows[d["time"][rows] <= t + 1e-9]
        i = int(shown[-1]) if shown.size else int(rows[0])
        position = np.array([d[f"plant.{a}"][i] for a in "xyz"], dtype=float)
        attitude = np.array([d[f"plant.{a}"][i] for a in ("phi", "theta", "psi")])
        hubs, tips = vehicle_at(position, attitude, flight.arm, self._thrust(flight, i))
        for line, (a, b) in zip(flight.arms[:2], ((0, 2), (1, 3))):
            line.set_data_3d(*np.column_stack([hubs[a], hubs[b]]))
        for line, hub, tip in zip(flight.arms[2:], hubs, tips):
            line.set_data_3d(*np.column_stack([hub, tip]))
        flight.hubs.set_data_3d(*hubs.T)
        back = shown[d["time"][shown] >= t - self.trail_span]
        flight.trail.set_data_3d(*(d[f"plant.{a}"][back] for a in "xyz"))
        look = self.runs.looks[flight.label]
        ended = look.end is not None and t >= look.end - 1e-9
        flight.status.set_text(f"{look.name} {look.stopped}" if ended else "")
        for pulse in flight.pulses:
            if pulse.time <= t <= pulse.time + max(pulse.width or 0.0, self.pulse_hold):
                self._pulse_arrow(flight, pulse, position)

    def _thrust(self, flight: _Flight, i: int) -> np.ndarray:
        """Each rotor's Omega^2 as the plant applied it, in units of hover (1 at hover)."""
        d = flight.data
        names = [f"plant.Omega2_applied_{r}" for r in range(1, 5)]
        if not all(n in d.dtype.names for n in names):
            limit = self.runs.limits.get(flight.label) or np.inf
            values = np.clip([d[f"controller.Omega2_{r}"][i] for r in range(1, 5)], 0.0, limit)
        else:
            values = np.array([d[n][i] for n in names], dtype=float)
        hover = flight.hover or float(np.nanmedian(
            [d[f"controller.Omega2_{r}"] for r in range(1, 5)])) or 1.0
        return np.nan_to_num(values / hover)

    def _pulse_arrow(self, flight: _Flight, pulse: Pulse, position: np.ndarray) -> None:
        """A red arrow ending at the vehicle, along the pulse's force (unknown: a marker)."""
        ax = flight.arms[0].axes
        length = 4 * flight.arm
        if pulse.force is None or not any(pulse.force):
            self.pulse_arrows.append(ax.text(*position, "  pulse", color=STOPPED_COLOUR,
                                             fontsize="small", animated=True))
            return
        direction = np.array(pulse.force) / math.hypot(*pulse.force)
        tail = position - length * direction
        self.pulse_arrows.append(ax.quiver(*tail, *(length * direction), color=STOPPED_COLOUR,
                                           lw=2.5, arrow_length_ratio=0.35, animated=True))
        self.pulse_arrows.append(ax.text(*tail, f"{pulse.text}\n", color=STOPPED_COLOUR,
                                         fontsize="small", ha="center", animated=True))


class _GifOfCanvas(animation.PillowWriter):
    """matplotlib's PillowWriter taking each frame as the canvas holds it (FlightAnimation.draw
    rendered it; a savefig would render it all again) in a 256-colour palette (a byte per
    pixel, as the GIF stores it, instead of three until the file is written)."""

    def grab_frame(self, **savefig_kwargs) -> None:
        frame = Image.frombuffer("RGBA", self.fig.canvas.get_width_height(),
                                 self.fig.canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        self._frames.append(frame.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE))


class _Mp4OfCanvas(animation.FFMpegWriter):
    """matplotlib's FFMpegWriter piping each frame to ffmpeg as the canvas holds it."""

    def grab_frame(self, **savefig_kwargs) -> None:
        self._proc.stdin.write(self.fig.canvas.buffer_rgba())


def frame_times(runs: Runs, settings: Settings) -> np.ndarray:
    """The simulated instant of each frame: evenly over the runs' span (or settings' part).

    Raises
    ------
    AnimationError
        When the part asked for lies outside the runs or is empty.
    """
    first = min(float(d["time"][0]) for d in runs.data.values())
    last = max(float(d["time"][-1]) for d in runs.data.values())
    start = first if settings.start is None else settings.start
    end = last if settings.end is None else settings.end
    if not (first <= start < end <= last):
        raise AnimationError(f"--start {start:g} / --end {end:g}: give {first:g} <= start < "
                             f"end <= {last:g} s, the runs' span")
    return np.linspace(start, end, settings.frames)


def animate(folders: Sequence[Path], output: Path, settings: Settings = Settings(),
            progress: Callable[[int, int], object] | None = None) -> Path:
    """Write the flight animation of the runs in `folders` to `output` (.gif or .mp4).

    Parameters
    ----------
    folders : sequence of Path
        Run folders holding results.csv (and summary.json, for the names, pulses and plant);
        one 3-D view each, side by side (at most MAX_PANELS), unless settings.overlay.
    output : Path
        The .gif (Pillow) or .mp4 (ffmpeg) to write; its folder must exist.
    settings : Settings
        Frames per second, playback duration, size, time span, overlay.
    progress : callable, optional
        Called as progress(frame, frames) before each frame is rendered.

    Returns
    -------
    Path
        `output`, written.

    Raises
    ------
    AnimationError
        For a format or an option that cannot be made (MP4 without ffmpeg included), a
        folder without results.csv or given twice, or an output folder that does not exist.
    ResultsError
        When a results.csv cannot be read or lacks a column the animation draws.
    """
    output = Path(output)
    writer_name = writer_for(output)
    labels = run_labels(folders)
    panels = 1 if settings.overlay else len(labels)
    if panels > MAX_PANELS:
        raise AnimationError(f"{len(labels)} runs side by side; at most {MAX_PANELS} (or "
                             "--overlay, one view for all)")
    size = check(settings, panels)
    if not output.parent.is_dir():
        raise AnimationError(f"-o {output}: the folder {output.parent} does not exist")
    runs = load_runs(labels)
    times = frame_times(runs, settings)
    movie = FlightAnimation(runs, times, size, settings.overlay)
    writer = (_GifOfCanvas if writer_name == "pillow" else _Mp4OfCanvas)(fps=settings.fps)
    try:
        with writer.saving(movie.figure, output, dpi=DPI):
            for frame in range(len(times)):
                if progress is not None:
                    progress(frame, len(times))
                movie.draw(frame)
                writer.grab_frame()
    except OSError as error:
        raise AnimationError(f"cannot write -o {output}: {error.strerror or error}") from None
    finally:
        plt.close(movie.figure)
    return output
