"""Four uPlot plots (velocity, acceleration, jerk, torque vs time) with ± limits, reference and cursor,
and a fifth of the hydraulics (swing motor and cylinder pressures, pump flow and power as % of their limits).

:func:`plot_arrays` is pure numpy; :class:`Plots` owns the viser handles. Each plot's
data columns are, in order: time, the four joints of the current plan (the swing, then
the arm's boom, arm and bucket), the four of the reference plan (NaN without one),
``+limit, −limit`` per joint (0, and hidden, for a joint held to no limit of that kind), and the time
cursor (NaN except two neighbouring samples that span the plot: a vertical line).
The current and reference plans share one clock (both start at rest at t = 0);
the shorter one rests at its end pose past its end. Auto-ranged series hold no NaN
(uPlot's range would turn NaN); the reference columns are hidden when there is none.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import numpy.typing as npt
import viser
import viser.uplot

from workbench.app.view import PLOT_KINDS, PlanView
from workbench.task.request import LIMIT_RANGES

JOINT_LABELS = ("swing", "boom", "arm", "bucket")
JOINT_COLORS = ("#c2255c", "#e8590c", "#1c7ed6", "#2f9e44")
"""Per joint of the machine, in its order (the swing first)."""
CURSOR_COLOR = "#868e96"
TITLES = {
    "velocity": "Joint velocity (rad/s)",
    "acceleration": "Joint acceleration (rad/s²)",
    "jerk": "Joint jerk (rad/s³)",
    "effort": "Joint torque (N·m)",
}
MAX_POINTS = 500
"""Points per series sent to the browser; longer plans keep each bin's largest magnitude.
The plots are ~410 px wide in 1280–1600 px windows: 500 points draw every pixel column
(under two device pixels per point on a 2× display) for half the data and drawing of 1000."""


AXIS_CHAR_PX = 7.0
"""Width of one character of a tick label in uPlot's axis font (12 px sans-serif; digits are 6.7 px, ``-`` and ``,``
narrower): an upper bound, so the widest label fits."""
AXIS_PAD_PX = 20.0
"""What an axis needs besides its labels (px): uPlot's tick marks (10) and their gap to the labels (5), and a margin."""


def widest_tick_label(peak: float) -> str:
    """The widest label uPlot writes on an axis spanning about ±``peak``: the most negative tick, with
    the thousands separator and as many decimals as a tick step of about ``peak``/20 needs."""
    peak = abs(float(peak)) if math.isfinite(peak) and peak > 0 else 1.0
    decimals = max(0, -math.floor(math.log10(peak / 20.0)))
    return f"-{1.1 * peak:,.{decimals}f}"


def y_axis_size(columns: tuple[npt.NDArray[np.float64], ...]) -> float:
    """Width (px) of the y axis of a plot of ``columns`` (the auto-ranged series, not x nor the cursor) that its
    widest tick label fits into, minus sign included."""
    finite = [np.abs(c[np.isfinite(c)]) for c in columns]
    peak = max((float(c.max()) for c in finite if c.size), default=1.0)
    return math.ceil(AXIS_PAD_PX + AXIS_CHAR_PX * len(widest_tick_label(peak)))


def axes_for(data: tuple[npt.NDArray[np.float64], ...]) -> tuple[viser.uplot.Axis, viser.uplot.Axis]:
    """The x axis titled with time in seconds, and a y axis as wide as :func:`y_axis_size` of ``data``'s series
    (the plot's title names the y quantity and unit)."""
    return viser.uplot.Axis(label="t (s)", labelSize=18), viser.uplot.Axis(size=y_axis_size(data[1:-1]))


def _padded(values: npt.NDArray[np.float64], length: int) -> npt.NDArray[np.float64]:
    """Rows past the end repeat the last one: after its duration a plan rests at its end pose."""
    if len(values) == 0:
        return np.zeros((length, values.shape[1]))
    out = np.empty((length, values.shape[1]))
    out[: len(values)] = values
    out[len(values) :] = values[-1]
    return out


def _sample_times(m: int, stride: int, rate_hz: float) -> npt.NDArray[np.float64]:
    """(m,) times in s of every ``stride``-th sample of a ``rate_hz`` clock."""
    return np.arange(m, dtype=np.float64) * (stride / rate_hz)


def peak_decimate(values: npt.NDArray[np.float64], stride: int) -> npt.NDArray[np.float64]:
    """(K, n) → (ceil(K/stride), n): per bin and column the sample of largest magnitude."""
    if stride <= 1:
        return values
    k, n = values.shape
    bins = math.ceil(k / stride)
    padded = np.full((bins * stride, n), np.nan)
    padded[:k] = values
    blocks = padded.reshape(bins, stride, n)
    magnitude = np.where(np.isnan(blocks), -1.0, np.abs(blocks))
    pick = magnitude.argmax(axis=1)[:, None, :]
    return np.take_along_axis(blocks, pick, axis=1)[:, 0, :]


def _on_clock(view: PlanView, kind: str, rate_hz: float) -> npt.NDArray[np.float64]:
    values = view.series[kind]
    if abs(view.rate_hz - rate_hz) < 1e-9:
        return values
    t = np.arange(math.ceil(view.t[-1] * rate_hz) + 1) / rate_hz
    return np.stack([np.interp(t, view.t, values[:, j]) for j in range(values.shape[1])], axis=1)


def plot_arrays(
    kind: str,
    current: PlanView,
    reference: PlanView | None = None,
    cursor_t: float | None = None,
    max_points: int = MAX_POINTS,
) -> tuple[npt.NDArray[np.float64], ...]:
    """The data tuple of one plot (see the module docstring for the column order)."""
    rate = current.rate_hz
    cur = current.series[kind]
    ref = _on_clock(reference, kind, rate) if reference is not None else np.zeros((0, cur.shape[1]))
    k = max(len(cur), len(ref))
    stride = max(1, math.ceil(k / max_points))
    cur_d = peak_decimate(_padded(cur, k), stride)
    ref_d = peak_decimate(_padded(ref, k), stride)
    m = len(cur_d)
    x = _sample_times(m, stride, rate)
    limit = current.limits[kind]
    held = np.array(limited(current, kind))
    bounds = []
    for j in range(len(limit)):
        level = limit[j] if held[j] else 0.0  # hidden (series_config), so out of the y range
        bounds += [np.full(m, level), np.full(m, -level)]
    cursor = np.full(m, np.nan)
    if cursor_t is not None and m >= 2:
        i = int(np.clip(np.searchsorted(x, cursor_t), 0, m - 2))
        finite = np.abs(cur_d[np.isfinite(cur_d)])
        drawn = float(limit[held].max()) if held.any() else 0.0
        span = 1.2 * max(drawn, float(finite.max()) if finite.size else 0.0, 1e-9)
        cursor[i], cursor[i + 1] = -span, span
    return (x, *cur_d.T, *ref_d.T, *bounds, cursor)


def limited(view: PlanView, kind: str) -> tuple[bool, ...]:
    """Per joint, whether the plan holds it to a ``kind`` limit: under the machine set (or an override of "no
    limit") it has none, and a line at the value standing for none (100 rad/s, 10⁴ rad/s²) would flatten the
    plot."""
    return tuple(bool(v < LIMIT_RANGES[kind][1]) for v in view.limits[kind])


def series_config(
    joint_labels: tuple[str, ...] = JOINT_LABELS, reference: bool = False, limits: tuple[bool, ...] | None = None
) -> tuple[viser.uplot.Series, ...]:
    """uPlot series options matching :func:`plot_arrays`'s columns; ``limits``: per joint, whether its ± limit
    lines are shown (all by default). A hidden series is left out of the y axis's range."""
    shown = limits if limits is not None else (True,) * len(joint_labels)
    series: list[viser.uplot.Series] = [viser.uplot.Series(label="t (s)")]
    for name, color in zip(joint_labels, JOINT_COLORS):
        series.append(viser.uplot.Series(label=name, stroke=color, width=2))
    for name, color in zip(joint_labels, JOINT_COLORS):
        series.append(
            viser.uplot.Series(
                label=f"{name} (reference)", stroke=color, width=1.5, dash=(6, 4), alpha=0.45, show=reference
            )
        )
    for name, color, show in zip(joint_labels, JOINT_COLORS, shown):
        for sign in "+−":
            series.append(
                viser.uplot.Series(label=f"{sign}{name} limit", stroke=color, width=1, dash=(2, 5), alpha=0.8,
                                   show=show)
            )
    series.append(viser.uplot.Series(label="time", stroke=CURSOR_COLOR, width=1.5, auto=False))
    return tuple(series)


HYDRAULIC_TITLE = "Hydraulics (% of limit: relief, pump max flow, available power)"
HYDRAULIC_COLORS = ("#7048e8", "#f08c00")
"""Pump flow and pump power (the swing motor's and the cylinders' pressures use their joints' colours)."""
LIMIT_COLOR = "#fa5252"


def hydraulic_arrays(
    current: PlanView, cursor_t: float | None = None, max_points: int = MAX_POINTS
) -> tuple[npt.NDArray[np.float64], ...]:
    """The hydraulic plot's data: time, each actuator's pressure (% of its relief: the swing motor,
    then the boom, arm and bucket cylinders), pump flow (% of the pump's largest), pump power (% of
    the available power), the 100 % limit and the cursor (as in :func:`plot_arrays`). Without
    hydraulic data every series is 0."""
    pct = current.hydraulic_percent
    k = len(current.t)
    if pct is None:
        values = np.zeros((k, current.q.shape[1] + 2))
    else:
        values = np.concatenate([pct["pressure"], pct["pump_flow"], pct["pump_power"]], axis=1)
    stride = max(1, math.ceil(k / max_points))
    shown = peak_decimate(values, stride)
    m = len(shown)
    x = _sample_times(m, stride, current.rate_hz)
    cursor = np.full(m, np.nan)
    if cursor_t is not None and m >= 2:
        i = int(np.clip(np.searchsorted(x, cursor_t), 0, m - 2))
        cursor[i], cursor[i + 1] = 0.0, 1.1 * max(100.0, float(shown.max()))
    return (x, *shown.T, np.full(m, 100.0), cursor)


def hydraulic_series(joint_labels: tuple[str, ...] = JOINT_LABELS) -> tuple[viser.uplot.Series, ...]:
    """uPlot series options matching :func:`hydraulic_arrays`'s columns."""
    series: list[viser.uplot.Series] = [viser.uplot.Series(label="t (s)")]
    for name, color in zip(joint_labels, JOINT_COLORS):
        series.append(viser.uplot.Series(label=f"{name} pressure", stroke=color, width=2))
    series.append(viser.uplot.Series(label="pump flow", stroke=HYDRAULIC_COLORS[0], width=2, dash=(8, 3)))
    series.append(viser.uplot.Series(label="pump power", stroke=HYDRAULIC_COLORS[1], width=2.5))
    series.append(viser.uplot.Series(label="limit 100 %", stroke=LIMIT_COLOR, width=1, dash=(2, 5)))
    series.append(viser.uplot.Series(label="time", stroke=CURSOR_COLOR, width=1.5, auto=False))
    return tuple(series)


def legend_html(joint_labels: tuple[str, ...] = JOINT_LABELS, reference: bool = False) -> str:
    """The joint plots' shared legend: a colour per joint, and what the dotted, grey and (with a reference
    kept) dashed lines are."""
    legend = " &nbsp; ".join(
        f'<span style="color:{color}">■</span> {name}' for name, color in zip(joint_labels, JOINT_COLORS)
    )
    dashed = " &nbsp; · &nbsp; dashed: reference" if reference else ""
    return (
        f'<div style="font-size:0.8em;padding:0 0.6em">{legend} &nbsp; · &nbsp; dotted: ± limit'
        f"{dashed} &nbsp; · &nbsp; grey line: playback time</div>"
    )


def hydraulic_legend_html(joint_labels: tuple[str, ...] = JOINT_LABELS) -> str:
    """The hydraulic plot's legend: each actuator's pressure in its joint's colour (the swing's is the swing
    motor, the others the cylinders), pump flow and power, the limit."""
    actuators = " &nbsp; ".join(
        f'<span style="color:{color}">■</span> {name} {"motor" if name == "swing" else "cylinder"}'
        for name, color in zip(joint_labels, JOINT_COLORS)
    )
    return (
        f'<div style="font-size:0.8em;padding:0 0.6em">pressure (% of relief): {actuators}'
        f' &nbsp; · &nbsp; <span style="color:{HYDRAULIC_COLORS[0]}">■</span> pump flow (% of max, dashed)'
        f' &nbsp; · &nbsp; <span style="color:{HYDRAULIC_COLORS[1]}">■</span> pump power (% of available)'
        f' &nbsp; · &nbsp; <span style="color:{LIMIT_COLOR}">dotted</span>: limit 100 %</div>'
    )


def time_scales(t_end_s: float) -> dict[str, viser.uplot.Scale]:
    """A plot's scales for a plan of ``t_end_s`` seconds: x fixed to the plan's clock [0, t_end_s], y automatic.

    The x range is sent with the plan rather than left to the page: with an automatic x scale viser's client
    re-ranges x only when the data's x extent changes, so a chart that misses its first range keeps none
    while later pushes of the same plan (the playback cursor) have the same extent. A fixed range is set when
    the chart is built and kept on every push (double-click restores it after a zoom)."""
    return {
        "x": viser.uplot.Scale(time=False, auto=False, range=(0.0, max(float(t_end_s), 1e-6))),
        "y": viser.uplot.Scale(auto=True),
    }


class Plots:
    """The legend and four plots in the current GUI container; :meth:`show` and :meth:`set_cursor` update them."""

    def __init__(self, gui: viser.GuiApi, joint_labels: tuple[str, ...] = JOINT_LABELS):
        self.legend = gui.add_html(legend_html(joint_labels))
        self._lock = threading.Lock()
        self._current: PlanView | None = None
        self._reference: PlanView | None = None
        self._cursor: float | None = None
        self.updates = 0
        self._labels = joint_labels
        self._with_reference = False
        self._limited: dict[str, tuple[bool, ...]] = {kind: (True,) * len(joint_labels) for kind in PLOT_KINDS}
        empty = (np.array([0.0, 1.0]), *([np.zeros(2)] * (len(series_config(joint_labels)) - 1)))
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        for kind in PLOT_KINDS:
            self.handles[kind] = gui.add_uplot(
                data=empty,
                series=series_config(joint_labels),
                title=TITLES[kind],
                scales=time_scales(1.0),
                legend=viser.uplot.Legend(show=False),
                aspect=2.2,
            )
        self.hydraulic: viser.GuiUplotHandle | None = None

    def add_hydraulic(self, gui: viser.GuiApi) -> None:
        """The hydraulic plot, in the current GUI container (its own tab: the Plan tab keeps four)."""
        with self._lock:
            # Not in ``handles`` (the joint plots, one column layout): pressures, pump flow and power.
            gui.add_html(hydraulic_legend_html(self._labels))
            self.hydraulic = gui.add_uplot(
                data=(np.array([0.0, 1.0]), *([np.zeros(2)] * (len(hydraulic_series(self._labels)) - 1))),
                series=hydraulic_series(self._labels),
                title=HYDRAULIC_TITLE,
                scales=time_scales(1.0),
                legend=viser.uplot.Legend(show=False),
                aspect=2.2,
            )
            if self._current is not None:
                self._push()

    def show(self, current: PlanView, reference: PlanView | None, cursor_t: float | None = None) -> None:
        """Redraw all four plots for a new plan (or a new reference)."""
        with self._lock:
            self._current, self._reference = current, reference
            if cursor_t is not None:
                self._cursor = cursor_t
            self._push()

    def set_cursor(self, t: float) -> None:
        """Move the time cursor to ``t`` (s)."""
        with self._lock:
            self._cursor = t
            if self._current is not None:
                self._push()

    def _push(self) -> None:
        current = self._current
        assert current is not None, "pushed once a plan is shown"
        compensated = current.outcome.request.gravity == "compensated"
        title = "Joint torque τ − g (N·m)" if compensated else TITLES["effort"]
        if self.handles["effort"].title != title:
            self.handles["effort"].title = title
        with_reference = self._reference is not None
        if with_reference != self._with_reference:
            self.legend.content = legend_html(self._labels, with_reference)
        for kind, handle in self.handles.items():
            held = limited(current, kind)
            if with_reference != self._with_reference or held != self._limited[kind]:
                handle.series = series_config(self._labels, with_reference, held)
                self._limited[kind] = held
            _show_data(handle, plot_arrays(kind, current, self._reference, self._cursor))
        if self.hydraulic is not None:
            _show_data(self.hydraulic, hydraulic_arrays(current, self._cursor))
        self._with_reference = with_reference
        self.updates += 1


def _show_data(handle: viser.GuiUplotHandle, data: tuple[npt.NDArray[np.float64], ...]) -> None:
    """Push a plot's columns, after its x range when the data's clock ends elsewhere (a new plan) and its
    y axis's width when its widest tick label changes."""
    scales = time_scales(float(data[0][-1]))
    if handle.scales != scales:
        handle.scales = scales
    axes = axes_for(data)
    if handle.axes != axes:
        handle.axes = axes
    handle.data = data
