"""
``analyze --animate``: a short GIF of a recorded run, drawn with matplotlib (Agg, Pillow).

Left, in 3-D: the arm as a stick figure through its Pinocchio link frames
(:meth:`~sr4c_contour.analysis.arm_frames.ArmFrames.stick_points`, from the recorded true joint
positions), the commanded path, and the executed TCP trace growing behind the tool, each piece
coloured by its true contour error (the colours of the RViz markers,
:func:`sr4c_contour.ros.conversions.error_colors`). Right: the contour error against time up to
the current frame, so the reader sees where along the path the error grows and by how much.

Frames are taken every ``1 / fps * speed`` seconds of sim time; the default plays a 10.7 s
run in about 5 s.
"""

from dataclasses import dataclass
import math
import pathlib
from typing import Optional

from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection
import numpy as np

from sr4c_contour.analysis.errors import AnimationError
from sr4c_contour.analysis.figure_plan import describe
from sr4c_contour.analysis.view import RunKinematics
from sr4c_contour.ros.conversions import ERROR_COLOR_ANCHORS, nice_full_scale

MM_PER_M = 1e3
UM_PER_M = 1e6
ERROR_CMAP = LinearSegmentedColormap.from_list('contour_error', ERROR_COLOR_ANCHORS)


@dataclass(frozen=True)
class AnimationOptions:
    """
    How the animation is sampled and drawn.

    :param fps: frames per second of the file.
    :param speed: sim seconds per second of the file (2 = twice as fast as the arm moved).
    :param width_in: figure width, inches.
    :param height_in: figure height, inches.
    :param dpi: pixels per inch.
    :param trace_step_s: sim time between two points of the drawn trace.
    """

    fps: float = 10.0
    speed: float = 2.0
    width_in: float = 9.0
    height_in: float = 4.2
    dpi: int = 80
    trace_step_s: float = 0.01

    def check(self) -> None:
        """
        Refuse values that cannot make an animation.

        :raises AnimationError: naming the option and the allowed range.
        """
        for name, low, high in (('fps', 1.0, 60.0), ('speed', 0.1, 100.0),
                                ('width_in', 2.0, 30.0), ('height_in', 2.0, 30.0),
                                ('dpi', 20, 300), ('trace_step_s', 1e-4, 1.0)):
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise AnimationError(f'animation option {name} = {value!r} is outside '
                                     f'[{low}, {high}]')


def frame_indices(t_s: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """
    Pick the samples shown in each frame: one every ``speed / fps`` s of sim time, and the last.

    :param t_s: (n,) ascending sample times, s.
    :param fps: frames per second.
    :param speed: sim seconds per second of animation.
    :return: ascending sample indices, first and last sample included.
    """
    t = np.asarray(t_s, dtype=float)
    wanted = np.arange(t[0], t[-1], speed / fps)
    indices = np.searchsorted(t, wanted)
    return np.unique(np.append(np.clip(indices, 0, t.size - 1), t.size - 1))


def _segments(points: np.ndarray) -> np.ndarray:
    return np.stack([points[:-1], points[1:]], axis=1)


def render_animation(run: RunKinematics, out_path: 'str | pathlib.Path',
                     options: Optional[AnimationOptions] = None,
                     frame_png: Optional['str | pathlib.Path'] = None,
                     frames_only: bool = False) -> pathlib.Path:
    """
    Write the animation of a run as a GIF.

    :param run: the run's kinematics (:func:`sr4c_contour.analysis.view.read_run_kinematics`).
    :param out_path: output file, ending in .gif.
    :param options: sampling and size (default :class:`AnimationOptions`).
    :param frame_png: if given, also write the frame at two thirds of the run as a PNG (to
        look at a frame without a GIF viewer).
    :param frames_only: write only ``frame_png``, no GIF.
    :return: the GIF written (the PNG with ``frames_only``).
    :raises AnimationError: for options out of range or an output that is not .gif.
    """
    options = AnimationOptions() if options is None else options
    options.check()
    out = pathlib.Path(out_path)
    if out.suffix.lower() != '.gif':
        raise AnimationError(f'animation output must end in .gif, got {str(out)!r}')
    out.parent.mkdir(parents=True, exist_ok=True)

    t = run.t_s - run.t_s[0]
    error = run.contour_error_m
    full_scale = nice_full_scale(float(np.max(error)))
    norm = Normalize(0.0, full_scale * UM_PER_M)
    period = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    every = max(1, round(options.trace_step_s / period))
    trace_index = np.unique(np.append(np.arange(0, t.size, every), t.size - 1))
    trace_mm = run.tcp_m[trace_index] * MM_PER_M
    trace_um = error[trace_index] * UM_PER_M
    path_mm = _path_samples(run) * MM_PER_M
    frames = frame_indices(t, options.fps, options.speed)
    q_all = [q for _, q in run.steps.values()]
    sticks = {int(i): run.frames.stick_points(q_all[i]) * MM_PER_M for i in frames}

    figure = Figure(figsize=(options.width_in, options.height_in), dpi=options.dpi)
    FigureCanvasAgg(figure)
    grid = figure.add_gridspec(1, 2, width_ratios=(1.3, 1.0), left=0.0, right=0.91,
                               bottom=0.14, top=0.88, wspace=0.24)
    arm_axes = figure.add_subplot(grid[0, 0], projection='3d')
    error_axes = figure.add_subplot(grid[0, 1])
    figure.suptitle(describe(dict(run.info.config.values), ('path', 'controller', 'plant')),
                    fontsize='medium')

    arm_axes.plot(*path_mm.T, color='0.6', linewidth=0.8, label='commanded path')
    trace = Line3DCollection(np.zeros((0, 2, 3)), cmap=ERROR_CMAP, norm=norm, linewidth=2.0)
    arm_axes.add_collection(trace)
    (arm_line,) = arm_axes.plot([], [], [], color='0.15', linewidth=3.0, marker='o',
                                markersize=3.5, label='arm (link frames)')
    (tool_dot,) = arm_axes.plot([], [], [], color='black', marker='o', markersize=4.0,
                                linestyle='none')
    every_stick = np.concatenate(list(sticks.values()) + [path_mm])
    low, high = every_stick.min(axis=0), every_stick.max(axis=0)
    span = float(np.max(high - low)) / 2.0
    centre = (low + high) / 2.0
    arm_axes.set_xlim(centre[0] - span, centre[0] + span)
    arm_axes.set_ylim(centre[1] - span, centre[1] + span)
    arm_axes.set_zlim(max(0.0, centre[2] - span), max(0.0, centre[2] - span) + 2.0 * span)
    arm_axes.set_box_aspect((1.0, 1.0, 1.0), zoom=1.15)
    arm_axes.view_init(elev=14.0, azim=-28.0)
    arm_axes.set_xlabel('X / mm', fontsize='small', labelpad=-4)
    arm_axes.set_ylabel('Y / mm', fontsize='small', labelpad=-4)
    arm_axes.set_zlabel('Z / mm', fontsize='small', labelpad=-4)
    arm_axes.tick_params(labelsize='x-small', pad=-2)
    arm_axes.legend(loc='upper left', fontsize='x-small', frameon=False)

    error_axes.plot([], [])
    error_line = LineCollection(np.zeros((0, 2, 2)), cmap=ERROR_CMAP, norm=norm, linewidth=1.5)
    error_axes.add_collection(error_line)
    error_axes.set_xlim(0.0, float(t[-1]))
    error_axes.set_ylim(0.0, full_scale * UM_PER_M * 1.05)
    error_axes.set_xlabel('time since start / s')
    error_axes.set_ylabel('contour error / um')
    error_axes.set_title('distance of the tool from the commanded path', fontsize='small')
    error_axes.grid(True, linewidth=0.3)
    (cursor,) = error_axes.plot([], [], color='black', marker='o', markersize=3.5,
                                linestyle='none')
    time_text = error_axes.text(0.02, 0.95, '', transform=error_axes.transAxes, va='top',
                                fontsize='small')
    colorbar = figure.colorbar(error_line, ax=error_axes, fraction=0.05, pad=0.02)
    colorbar.set_label('trace colour: contour error / um', fontsize='small')
    colorbar.ax.tick_params(labelsize='x-small')

    def draw(sample: int):
        shown = int(np.searchsorted(trace_index, sample, side='right'))
        points = np.vstack([trace_mm[:shown], run.tcp_m[sample] * MM_PER_M])
        values = np.append(trace_um[:shown], error[sample] * UM_PER_M)
        if points.shape[0] >= 2:
            trace.set_segments(_segments(points))
            trace.set_array(values[1:])
            xy = np.column_stack([np.append(t[trace_index[:shown]], t[sample]), values])
            error_line.set_segments(_segments(xy))
            error_line.set_array(values[1:])
        stick = sticks[sample]
        arm_line.set_data_3d(stick[:, 0], stick[:, 1], stick[:, 2])
        tool_dot.set_data_3d([stick[-1, 0]], [stick[-1, 1]], [stick[-1, 2]])
        cursor.set_data([t[sample]], [error[sample] * UM_PER_M])
        time_text.set_text(f't = {t[sample]:5.2f} s   error {error[sample] * UM_PER_M:6.1f} um')
        return trace, arm_line, tool_dot, error_line, cursor, time_text

    if frame_png is not None:
        draw(int(frames[(2 * len(frames)) // 3]))
        figure.savefig(frame_png, dpi=options.dpi)
        if frames_only:
            return pathlib.Path(frame_png)
    movie = animation.FuncAnimation(figure, draw, frames=[int(i) for i in frames],
                                    blit=False, repeat=False)
    movie.save(out, writer=animation.PillowWriter(fps=options.fps), dpi=options.dpi)
    return out


def _path_samples(run: RunKinematics, count: int = 1000) -> np.ndarray:
    curve = run.info.setup.commanded_path
    return curve.derivatives(np.linspace(curve.u_start, curve.u_end, count), 0)[0]
