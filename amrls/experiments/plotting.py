"""Figures (matplotlib, no display needed): learning curves with confidence bands, distributions of per-run
values, and how they are saved (format and resolution from ``reproduce --format/--dpi``)."""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FORMATS = ("png", "pdf", "svg")
"""The figure formats ``reproduce --format`` offers."""
DEFAULT_DPI = 150
DEFAULT_FORMAT = "png"
"""The figures' file format and resolution unless :func:`figure_options` sets them (``reproduce --format/--dpi``)."""
_OPTIONS = {"format": DEFAULT_FORMAT, "dpi": DEFAULT_DPI}


@contextlib.contextmanager
def figure_options(format: str | None = None, dpi: int | None = None):
    """Within the block, :func:`save_figure` writes ``format`` (png, pdf, svg) at ``dpi`` dots per inch
    (``None`` keeps the current setting)."""
    if format is not None and format not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {format!r}")
    if dpi is not None and not 10 <= dpi <= 2400:
        raise ValueError(f"dpi must lie in 10..2400, got {dpi}")
    saved = dict(_OPTIONS)
    _OPTIONS.update({k: v for k, v in (("format", format), ("dpi", dpi)) if v is not None})
    try:
        yield dict(_OPTIONS)
    finally:
        _OPTIONS.update(saved)


def save_figure(fig, path: Path) -> Path:
    """Save ``fig`` at ``path`` with the suffix and dpi of :func:`figure_options`, close it; the path written."""
    path = Path(path).with_suffix("." + _OPTIONS["format"])
    fig.savefig(path, dpi=_OPTIONS["dpi"], **({"metadata": {"Date": None}} if _OPTIONS["format"] == "svg" else {}))
    plt.close(fig)
    return path


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` entries (fewer at the start) along the last axis, same shape."""
    values = np.asarray(values, dtype=np.float64)
    csum = np.cumsum(values, axis=-1)
    out = csum.copy()
    out[..., window:] = csum[..., window:] - csum[..., :-window]
    counts = np.minimum(np.arange(1, values.shape[-1] + 1), window)
    return out / counts


def mean_interval(runs: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``runs`` ``(R, E)``: the mean over the R runs and its two-sided Student-t interval at
    ``level`` (mean ± t_{R−1}·s/√R, s the sample standard deviation); with one run the interval is the mean."""
    from scipy import stats

    runs = np.asarray(runs, dtype=np.float64)
    mean = runs.mean(axis=0)
    n = runs.shape[0]
    if n < 2:
        return mean, mean.copy(), mean.copy()
    half = stats.t.ppf(0.5 + level / 2, n - 1) * runs.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def readable_log_axis(axis) -> None:
    """Ticks at 1, 2, 5 × 10^k labelled as plain numbers (20, 50, 100, 1,000), not 2×10^1 (an ``ax.yaxis``)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}" if v >= 1 else f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


PAPER_MARKER = dict(marker="D", s=46, facecolors="white", edgecolors="k", linewidths=1.4, zorder=5)
"""How every figure marks the dissertation's value: a hollow black diamond, never a line that could be
mistaken for an error bar's cap."""


MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
"""One marker per curve of :func:`learning_curves`, in order."""


def curve_markers(index: int, n_curves: int, n_points: int = 0, marks: int = 10, log_x: bool = False) -> dict:
    """Plot keywords that mark curve ``index`` of ``n_curves`` with its own marker about ``marks`` times, each
    curve's marks shifted along x from the others', so that curves which coincide (every learner at the
    shortest path after convergence) stay visible one beside the other instead of hidden under the last drawn.

    ``log_x``: the marks are spaced evenly along the drawn line (a log x axis) rather than every
    ``n_points / marks`` points.
    """
    shift = index / max(n_curves, 1)
    if log_x:
        every = (shift / marks, 1.0 / marks)
    else:
        step = max(1, n_points // marks)
        every = (int(shift * step), step)
    return dict(marker=MARKERS[index % len(MARKERS)], markersize=4.5, markevery=every)


def learning_curves(path: Path, curves: dict[str, np.ndarray], *, title: str, episodes: tuple[int, int] | None = None,
                    ylabel: str = "steps to goal (mean over runs)", log: bool = False, shade: tuple[int, int] | None = None,
                    hline: float | None = None, hline_label: str = "", window: int = 1,
                    colours: dict[str, str] | None = None, level: float | None = 0.95) -> Path:
    """Plot the per-episode mean of each ``(runs, episodes)`` array in ``curves``; episodes count from 1.

    Around each mean a band shows its ``level`` Student-t confidence interval over the runs
    (:func:`mean_interval`; ``level=None``: no band), and each legend entry gives its number of runs.
    ``window > 1`` plots the trailing moving average of each run's curve instead (and says so in the
    title); ``colours`` fixes the colour of named curves; ``log`` a log y axis with plain-number ticks.
    """
    colours = colours or {}
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    floor = None
    for i, (label, steps) in enumerate(curves.items()):
        runs = np.atleast_2d(np.asarray(steps, dtype=float))
        mean, lo, hi = mean_interval(moving_average(runs, window) if window > 1 else runs, level or 0.95)
        x = np.arange(1, mean.size + 1)
        first, last = episodes if episodes else (1, mean.size)
        keep = (x >= first) & (x <= last)
        (line,) = ax.plot(x[keep], mean[keep], label=f"{label} (n = {runs.shape[0]})", color=colours.get(label),
                          lw=1.6 if label.startswith("AMRLS") else 1.1,
                          **curve_markers(i, len(curves), int(keep.sum())))
        if level is not None and runs.shape[0] > 1:
            if log:  # a band reaching zero or below cannot be drawn on a log axis: clip it under the curve
                positive = mean[keep][mean[keep] > 0]
                floor = positive.min() / 2 if positive.size else 1.0
                lo = np.maximum(lo, floor)
            ax.fill_between(x[keep], lo[keep], hi[keep], color=line.get_color(), alpha=0.18, lw=0)
    if shade:
        ax.axvspan(shade[0], shade[1], color="0.85", label="obstacle present")
    if hline is not None:
        ax.axhline(hline, color="k", ls=":", lw=1, label=hline_label)
    if log:
        ax.set_yscale("log")
        readable_log_axis(ax.yaxis)
    elif all(np.min(steps) >= 0 for steps in curves.values()) and ax.get_ylim()[0] < 0:
        ax.set_ylim(bottom=0)  # counts: a wide band of few runs must not draw the axis below zero
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    notes = []
    if window > 1:
        notes.append(f"{window}-episode moving average")
    if level is not None:
        notes.append(f"shaded: {100 * level:g} % t-interval of the mean")
    if notes:
        title = f"{title}\n(mean over runs; {'; '.join(notes)})"
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def distribution_panel(ax, values: dict[str, np.ndarray], *, paper: dict[str, float | None] | None = None,
                       colours: dict[str, str] | None = None, paper_label: str = "dissertation (mean)",
                       log: bool = False) -> None:
    """One box per label of its runs' values — median, quartiles, whiskers to the furthest run within 1.5 IQR
    — with every run as a dot, the runs' mean as a cross (to compare with a published mean), and the
    dissertation's value of each label as :data:`PAPER_MARKER`.

    For skewed or capped per-run values (episodes to success capped at a failure count, CPU times), where a
    mean ± standard deviation bar would misstate the spread or run below zero. ``log``: a log y axis with
    plain-number ticks, for values that span orders of magnitude (a few very long runs).
    """
    labels = list(values)
    x = np.arange(len(labels))
    colours = colours or {}
    data = [np.asarray(values[label], dtype=float) for label in labels]
    boxes = ax.boxplot(data, positions=x, widths=0.55, patch_artist=True, showfliers=False,
                       medianprops=dict(color="k", lw=1.6), whiskerprops=dict(lw=1), capprops=dict(lw=1))
    for patch, label in zip(boxes["boxes"], labels):
        patch.set(facecolor=colours.get(label, "tab:blue"), alpha=0.45, edgecolor="0.2")
    for i, runs in enumerate(data):
        offsets = np.linspace(-0.18, 0.18, runs.size) if runs.size > 1 else np.zeros(1)  # spread, no randomness
        ax.scatter(i + offsets, runs, s=9, color="0.15", alpha=0.6, zorder=3, lw=0)
    boxes["boxes"][0].set_label("measured runs: median, quartiles, 1.5 IQR")
    ax.scatter(x, [runs.mean() for runs in data], marker="x", s=34, color="k", lw=1.4, zorder=4,
               label="measured (mean)")
    if paper:
        shown = [(i, paper.get(label)) for i, label in enumerate(labels) if paper.get(label) is not None]
        if shown:
            ax.scatter([i for i, _ in shown], [v for _, v in shown], label=paper_label, **PAPER_MARKER)
    ax.set_xticks(x, labels, fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    if log:
        ax.set_yscale("log")
        readable_log_axis(ax.yaxis)


class FlightRow(NamedTuple):
    """One row of :func:`flight_panels`: its axis label, a band to shade (``(low, high)`` or None) and what the
    band means (its legend entry), and whether it is an input held over each step (the elevator angle)."""

    label: str
    band: tuple[float, float] | None = None
    steps: bool = False
    band_label: str = ""


class Flight(NamedTuple):
    """A flight for :func:`flight_panels`: ``t (n + 1,)``, ``values (n + 1, rows)`` in display units, and the time
    of its first broken rule (NaN: none)."""

    t: np.ndarray
    values: np.ndarray
    failed_at: float = float("nan")


INPUT_BINS = 40
"""About how many bins an input row's time axis is cut into (:func:`input_bins`)."""
FIRST_RUN, OTHER_RUNS, INPUT_COLOUR = "tab:blue", "0.6", "tab:purple"
SWINGS = INPUT_BINS // 2
"""An input that travels more than this many times its range (full swings, one per two bins) switches too
often to be drawn step by step: a learned policy's bang-bang travels hundreds, a rounded LQR's a few."""


def input_bins(span: float, bins: int = INPUT_BINS) -> np.ndarray:
    """Bin edges over ``[0, span]``, about ``bins`` of them, each 1, 2 or 5 × 10^k seconds wide (the nearest:
    0.5 s over 20 s, 2 s over 100 s)."""
    raw = span / bins
    power = 10.0 ** math.floor(math.log10(raw))
    width = min((m * power for m in (1, 2, 5, 10)), key=lambda w: abs(math.log(w / raw)))
    return np.arange(0.0, span + width * 0.999, width)


def chatters(flights: list[Flight], column: int) -> bool:
    """Whether an input switches so often (a learned policy's bang-bang, every step) that a step trace of it
    would be a solid block: some flight's total variation exceeds :data:`SWINGS` times its range."""
    for f in flights:
        held = f.values[:-1, column]
        swing = np.ptp(held) if held.size else 0.0
        if swing > 0 and np.abs(np.diff(held)).sum() > SWINGS * swing:
            return True
    return False


def binned_input(flight: Flight, column: int, edges: np.ndarray) -> np.ndarray:
    """The mean of an input held over each step (sample k over ``[t_k, t_{k+1})``) in each bin of ``edges``;
    NaN where the flight has no step (it ended earlier)."""
    t, held = flight.t[:-1], flight.values[:-1, column]
    tolerance = 1e-9 * (edges[1] - edges[0])  # a step at k·τ = an edge in exact arithmetic starts that bin
    index = np.searchsorted(edges, t + tolerance, side="right") - 1
    keep = (index >= 0) & (index < edges.size - 1)
    counts = np.bincount(index[keep], minlength=edges.size - 1)
    sums = np.bincount(index[keep], weights=held[keep], minlength=edges.size - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _input_row(ax, flights: list[Flight], reference: Flight | None, column: int, edges: np.ndarray) -> None:
    """An input that switches every step is a solid block at the figure's scale: draw the median over the runs
    of its mean over each bin as a step trace, the interquartile range over the runs as a band."""
    if flights:
        means = np.array([binned_input(f, column, edges) for f in flights])
        runs = np.isfinite(means).sum(axis=0)
        with np.errstate(invalid="ignore"):
            quartiles = np.array([np.nanpercentile(means[:, b], (25, 50, 75)) if runs[b] else (np.nan,) * 3
                                  for b in range(means.shape[1])]).T
        if len(flights) > 1:
            ax.stairs(quartiles[2], edges, baseline=quartiles[0], fill=True, color=INPUT_COLOUR, alpha=0.22, lw=0)
        ax.stairs(quartiles[1], edges, baseline=None, color=INPUT_COLOUR, lw=1.4, zorder=3)
    if reference is not None:
        ax.stairs(binned_input(reference, column, edges), edges, baseline=None, color="k", ls="--", lw=0.8, zorder=4)


def flight_legend(*, runs: int, reference_label: str, band_labels: list[str], failed: bool, input_label: str | None,
                  bin_width: float) -> tuple[list, list[str]]:
    """Handles and labels for every line, band and marker :func:`flight_panels` draws (those it drew)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    entries = [(Line2D([], [], color=FIRST_RUN, lw=1.4), "first run" if runs > 1 else "the flight")]
    if runs > 1:
        entries.append((Line2D([], [], color=OTHER_RUNS, lw=0.6), "other runs"))
    if reference_label:
        entries.append((Line2D([], [], color="k", ls="--", lw=0.8), reference_label))
    entries += [(Patch(color="tab:green", alpha=0.25, lw=0), label) for label in band_labels]
    if failed:
        entries.append((Line2D([], [], color="tab:red", ls=":", lw=1), "first run breaks a rule of its task"))
    if input_label is not None:
        entries.append((Line2D([], [], color=INPUT_COLOUR, lw=1.4),
                        f"{input_label}: median over runs of its {bin_width:g}-s mean"))
        if runs > 1:
            entries.append((Patch(color=INPUT_COLOUR, alpha=0.22, lw=0),
                            f"{input_label}: interquartile range over runs"))
    return [h for h, _ in entries], [label for _, label in entries]


def flight_panels(path: Path, columns: dict[str, list[Flight]], rows: tuple[FlightRow, ...], title: str,
                  reference: Flight | None = None, reference_label: str = "") -> Path:
    """Flights against time (the aircraft figures of §5.5): one column per controller, one row per variable.

    In a column every run is drawn thin and the first bold; ``reference`` (a designed controller) dashed in
    every column; a dotted red line where the first run broke a rule of its task. A row of an input held
    over each step (``FlightRow.steps``, the elevator angle) is a step trace; where it :func:`chatters` (a
    learned policy switches it every step) it is instead the median over the runs of its mean over bins of
    :func:`input_bins`, with the interquartile range over the runs as a band (the panel says so). A legend
    under the panels names every line, band and marker.
    """
    fig, axes = plt.subplots(len(rows), len(columns), figsize=(3.1 * len(columns), 2.0 * len(rows) + 0.7), dpi=110,
                             sharex=True, sharey="row", squeeze=False, layout="constrained")
    span = max((f.t[-1] for flights in columns.values() for f in flights), default=1.0)
    edges = input_bins(float(span))
    failed = binned = False
    for j, (label, flights) in enumerate(columns.items()):
        for i, row in enumerate(rows):
            ax = axes[i, j]
            if row.steps and chatters(flights, i):
                _input_row(ax, flights, reference, i, edges)
                ax.text(0.98, 0.95, f"{edges[1]:g}-s means", transform=ax.transAxes, ha="right", va="top", fontsize=7)
                binned = True
            else:
                style = "steps-post" if row.steps else "default"
                for k, f in enumerate(flights):
                    ax.plot(f.t, f.values[:, i], lw=1.4 if k == 0 else 0.5, color=FIRST_RUN if k == 0 else OTHER_RUNS,
                            alpha=1.0 if k == 0 else 0.5, zorder=3 if k == 0 else 2, drawstyle=style)
                if reference is not None:
                    ax.plot(reference.t, reference.values[:, i], "k--", lw=0.8, zorder=4, drawstyle=style)
            if row.band is not None:
                ax.axhspan(*row.band, color="tab:green", alpha=0.12, lw=0)
            if flights and not math.isnan(flights[0].failed_at):
                ax.axvline(flights[0].failed_at, color="tab:red", ls=":", lw=1)
                failed = True
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(row.label, fontsize=9)
            if i == 0:
                ax.set_title(label, fontsize=9)
        axes[-1, j].set_xlabel("t (s)")
    inputs = [row.label.split(" (")[0] for row in rows if row.steps]
    bands = [row.band_label for row in rows if row.band is not None and row.band_label]
    handles, labels = flight_legend(runs=max((len(f) for f in columns.values()), default=0),
                                    reference_label=reference_label if reference is not None else "",
                                    band_labels=bands, failed=failed,
                                    input_label=inputs[0] if inputs and binned else None, bin_width=float(edges[1]))
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(handles)), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)
