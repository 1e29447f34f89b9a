"""Figures of the book: one figure style, and plots drawn into a given matplotlib Axes.

The style
---------
Every chapter calls :func:`use_book_style` once, right after ``%matplotlib inline``::

    %matplotlib inline
    import matplotlib.pyplot as plt
    from robotsense import plotting

    plotting.use_book_style()
    fig, ax = plt.subplots(figsize=plotting.figsize("text", 0.45))

It sets matplotlib's parameters (figure size, font sizes, layout) and makes IPython
show every figure as a high-resolution PNG (:data:`PNG_DPI`, two image pixels per
screen pixel) displayed at its size in inches times :data:`CSS_PX_PER_INCH`. A figure
:data:`TEXT_WIDTH_IN` wide therefore fills the book's text column (:data:`TEXT_WIDTH_PX`
at a 1280 px window) exactly, and a label of ``s`` points is ``s * 96 / 72`` screen
pixels tall: the 9 pt tick labels come out at 12 px. Wide figures (maps, rows of many
panels) use :data:`FULL_WIDTH_IN` and the cell tag ``full-width``. The PNG records
its smallest font size (text chunk ``robotsense:min-font-pt``), which the book's
browser test uses to check that every label is legible.

The plots
---------
Every ``plot_*`` function takes an ``ax`` (a :class:`matplotlib.axes.Axes`) as first
argument, draws into it and returns it; nothing here touches pyplot's global state, so
the functions work with any backend and in any figure layout::

    fig, ax = plt.subplots()
    plot_calibration(ax, d, reading, fit)

This module does not import matplotlib at import time (only inside the functions that
need it), so importing :mod:`robotsense` stays light.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ._validate import as_array
from .calibration import InfraredFit, RangeModel, infrared_reading, rms
from .sensors import LIDARS, LidarSpec

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.typing import LegendLocType, RcKeyType

__all__ = [
    "CSS_PX_PER_INCH",
    "FONT_PT",
    "FULL_WIDTH_IN",
    "FULL_WIDTH_PX",
    "MIN_FONT_KEY",
    "PNG_DPI",
    "SMALL_FONT_PT",
    "TEXT_WIDTH_IN",
    "TEXT_WIDTH_PX",
    "book_rcparams",
    "figsize",
    "figure_png",
    "legend_below",
    "plot_calibration",
    "plot_density",
    "plot_lidar_specs",
    "plot_quadrature",
    "plot_range_model",
    "plot_residuals",
    "smallest_font_pt",
    "use_book_style",
]

# --------------------------------------------------------------------------- the style
#: screen (CSS) pixels per inch of a figure: the CSS inch, 96 px
CSS_PX_PER_INCH = 96
#: width of the book's text column at a 1280 px window (a code cell's output area), px
TEXT_WIDTH_PX = 672
#: width of a cell tagged ``full-width`` at a 1280 px window, px (the theme allows ~920;
#: a little less keeps a margin to the page's table of contents)
FULL_WIDTH_PX = 912
#: figure width that fills the text column, in inches (7.0)
TEXT_WIDTH_IN = TEXT_WIDTH_PX / CSS_PX_PER_INCH
#: figure width of a full-width figure, in inches (9.5)
FULL_WIDTH_IN = FULL_WIDTH_PX / CSS_PX_PER_INCH
#: resolution of the PNG files: two image pixels per screen pixel (sharp on hi-DPI screens)
PNG_DPI = 2 * CSS_PX_PER_INCH
#: font size of labels and titles, pt (13.3 px on screen)
FONT_PT = 10.0
#: font size of tick labels and legends, pt (12 px on screen)
SMALL_FONT_PT = 9.0
#: PNG text chunk holding the smallest font size of the figure, in pt
MIN_FONT_KEY = "robotsense:min-font-pt"

_WIDTHS = {"text": TEXT_WIDTH_IN, "full": FULL_WIDTH_IN}


def figsize(width: str | float = "text", aspect: float = 0.45) -> tuple[float, float]:
    """Size ``(width, height)`` in inches of a book figure.

    Parameters
    ----------
    width : {"text", "full"} or float, optional
        ``"text"`` fills the text column (:data:`TEXT_WIDTH_IN`), ``"full"`` the width of
        a ``full-width`` cell (:data:`FULL_WIDTH_IN`); a number is a fraction of the
        text column in (0, 1] (a small figure, e.g. 0.6 for a square plot).
    aspect : float, optional
        Height over width, > 0 (default 0.45).

    Returns
    -------
    tuple of float
        ``(width_in, height_in)`` for ``plt.subplots(figsize=...)``.
    """
    if isinstance(width, str):
        if width not in _WIDTHS:
            raise ValueError(f"width must be 'text', 'full' or a fraction (got {width!r})")
        w = _WIDTHS[width]
    else:
        frac = float(width)
        if not 0.0 < frac <= 1.0:
            raise ValueError(
                f"width as a fraction of the text column must be in (0, 1] (got {frac})"
            )
        w = frac * TEXT_WIDTH_IN
    if not (np.isfinite(aspect) and aspect > 0):
        raise ValueError(f"aspect must be > 0 (got {aspect})")
    return (w, w * float(aspect))


def book_rcparams() -> dict[RcKeyType, Any]:
    """The matplotlib parameters of the book's figure style (see the module docstring).

    Opaque white backgrounds (the page's dark theme shows the figures inverted, by CSS
    in ``_static/``, so black text becomes light), font sizes :data:`FONT_PT` and
    :data:`SMALL_FONT_PT`, text-column width, constrained layout.
    """
    return {
        "figure.figsize": figsize("text", 0.45),
        "figure.dpi": CSS_PX_PER_INCH,
        "figure.constrained_layout.use": True,
        "figure.facecolor": "white",
        "savefig.facecolor": "white",
        "savefig.dpi": PNG_DPI,
        "savefig.transparent": False,
        "font.size": FONT_PT,
        "axes.titlesize": FONT_PT + 1,
        "axes.labelsize": FONT_PT,
        "xtick.labelsize": SMALL_FONT_PT,
        "ytick.labelsize": SMALL_FONT_PT,
        "legend.fontsize": SMALL_FONT_PT,
        "legend.title_fontsize": SMALL_FONT_PT,
        "figure.titlesize": FONT_PT + 2,
        "axes.formatter.use_mathtext": True,
    }


def smallest_font_pt(fig: Figure) -> float:
    """The smallest font size (pt) of the texts a figure draws.

    Draws the figure (without rendering, so that tick labels get their text), then
    walks the artists as drawing does: invisible artists and the axes (ticks, tick
    labels) of an Axes switched off with ``ax.axis("off")`` are skipped, as are empty
    texts. Returns ``inf`` for a figure without text.
    """
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis
    from matplotlib.text import Text

    fig.draw_without_rendering()  # tick labels get their text when the figure is drawn
    sizes: list[float] = []
    todo: list[Any] = [fig]
    while todo:
        artist = todo.pop()
        if not artist.get_visible():
            continue
        if isinstance(artist, Text) and artist.get_text().strip():
            sizes.append(float(artist.get_fontsize()))
        children = artist.get_children()
        if isinstance(artist, Axes) and not artist.axison:
            children = [c for c in children if not isinstance(c, Axis)]
        todo.extend(children)
    return min(sizes) if sizes else float("inf")


def figure_png(fig: Figure) -> tuple[str, dict[str, int]] | None:
    """A figure as the book shows it: base64 PNG at :data:`PNG_DPI` and display metadata.

    The IPython formatter that :func:`use_book_style` installs. The PNG is cropped to
    its content (``bbox_inches="tight"``), records the figure's smallest font size in
    the text chunk :data:`MIN_FONT_KEY`, and the metadata give its display width in
    screen pixels (half its pixel width), which myst-nb writes into the page.

    Returns
    -------
    (str, dict) or None
        ``(png_base64, {"width": px})`` (IPython files the metadata under
        ``image/png``); None for an empty figure.
    """
    if not fig.axes and not fig.lines and not fig.texts and not fig.images:
        return None
    if fig.canvas is None:  # pragma: no cover - a Figure always has a canvas since mpl 3.1
        from matplotlib.backend_bases import FigureCanvasBase

        FigureCanvasBase(fig)
    buf = io.BytesIO()
    min_font = smallest_font_pt(fig)
    fig.canvas.print_figure(
        buf,
        format="png",
        dpi=PNG_DPI,
        bbox_inches="tight",
        pad_inches=0.04,
        facecolor="white",
        metadata={MIN_FONT_KEY: f"{min_font:g}"},
    )
    data = buf.getvalue()
    width_px = int.from_bytes(data[16:20], "big")  # IHDR: width of the PNG
    shown = max(1, round(width_px * CSS_PX_PER_INCH / PNG_DPI))
    return base64.b64encode(data).decode("ascii"), {"width": shown}


def use_book_style(shell: Any = None) -> None:
    """Apply the book's figure style: matplotlib parameters and IPython's PNG output.

    Call it once per notebook, after ``%matplotlib inline``. Outside IPython (no
    shell given and none running) only the matplotlib parameters are set.

    Parameters
    ----------
    shell : IPython InteractiveShell, optional
        Default: the running shell (``IPython.get_ipython()``), if any.
    """
    import matplotlib as mpl
    from matplotlib.figure import Figure

    mpl.rcParams.update(book_rcparams())
    if shell is None:
        try:
            from IPython import get_ipython
        except ImportError:  # pragma: no cover - IPython comes with the course environment
            return
        shell = get_ipython()
    if shell is None:
        return
    formatters = shell.display_formatter.formatters
    for mime, formatter in formatters.items():
        if mime != "image/png":
            formatter.pop(Figure, None)  # one output per figure: the PNG
    formatters["image/png"].for_type(Figure, figure_png)


def legend_below(ax: Axes, *, gap_pt: float = 4.0, **kwargs: Any) -> Any:
    """A legend under an Axes, clear of its tick labels and x label, so it hides no data.

    The legend is centred under the Axes, ``gap_pt`` points below the lowest text of
    its x axis (measured when this is called: set the ticks and the x label first).
    The offset is in points, so it stays right when constrained layout (on in the book
    style) later shrinks the Axes to make room for the legend; Axes in the same row
    keep a common bottom edge.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    gap_pt : float, optional
        Space between the x axis' texts and the legend's frame, pt, >= 0 (default 4).
    **kwargs
        Passed to :meth:`matplotlib.axes.Axes.legend` (e.g. ``ncols``, ``fontsize``);
        ``loc``, ``bbox_to_anchor`` and ``bbox_transform`` are set here.

    Returns
    -------
    matplotlib.legend.Legend
    """
    from matplotlib.transforms import offset_copy

    _check_ax(ax)
    if not (np.isfinite(gap_pt) and gap_pt >= 0):
        raise ValueError(f"gap_pt must be >= 0 (got {gap_pt})")
    for key in ("loc", "bbox_to_anchor", "bbox_transform"):
        if key in kwargs:
            raise ValueError(f"{key} is set by legend_below and cannot be given")
    fig = ax.get_figure(root=True)
    if fig is None:
        raise ValueError("ax must belong to a figure")
    fig.draw_without_rendering()  # tick labels get their text and size
    below = ax.xaxis.get_tightbbox()  # measured with the figure's renderer
    depth_px = max(0.0, ax.bbox.y0 - below.y0) if below is not None else 0.0
    depth_pt = depth_px * 72.0 / fig.dpi + gap_pt
    transform = offset_copy(ax.transAxes, fig=fig, y=-depth_pt, units="points")
    return ax.legend(
        loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=transform, **kwargs
    )


def _check_ax(ax: object) -> None:
    if not (hasattr(ax, "plot") and hasattr(ax, "set_xlabel")):
        raise ValueError(f"ax must be a matplotlib Axes (got {type(ax).__name__})")


def _same_1d(x: ArrayLike, y: ArrayLike, xname: str, yname: str) -> tuple[np.ndarray, np.ndarray]:
    xa = as_array(x, xname, finite=False).ravel()
    ya = as_array(y, yname, finite=False).ravel()
    if xa.shape != ya.shape:
        raise ValueError(
            f"{xname} and {yname} must have the same length (got {xa.size} and {ya.size})"
        )
    return xa, ya


def _label(
    ax: Axes, xlabel: str, ylabel: str, title: str, legend_loc: LegendLocType | None
) -> Axes:
    """Set the axis labels and title of ``ax``, and its legend at ``legend_loc`` (None: none)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend_loc is not None:
        ax.legend(loc=legend_loc)
    return ax


def plot_lidar_specs(ax: Axes, lidars: Sequence[LidarSpec] = LIDARS) -> Axes:
    """Detection ranges of laser scanners as horizontal bars on a log distance axis.

    One line per scanner from its minimum range (or 1 cm if none is given, drawn
    dashed) to its maximum range; the label gives field of view, resolution, beams
    per scan and price (the scanners of :data:`robotsense.sensors.LIDARS`; laser
    scanners as in Siegwart, Nourbakhsh & Scaramuzza 2011, ch. 4).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    lidars : sequence of LidarSpec, optional
        Default :data:`robotsense.sensors.LIDARS`.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax`` with ``len(lidars)`` lines, x label "detection range (m)".
    """
    _check_ax(ax)
    specs = list(lidars)
    if not specs or not all(isinstance(s, LidarSpec) for s in specs):
        raise ValueError("lidars must be a non-empty sequence of LidarSpec")
    for i, spec in enumerate(specs):
        lo = spec.range_min_m if spec.range_min_m is not None else 0.01
        style = "-" if spec.range_min_m is not None else "--"
        ax.plot(
            [lo, spec.range_max_m],
            [i, i],
            style,
            marker="|",
            markersize=12,
            linewidth=6,
            label=(
                f"{spec.name}: {spec.fov_deg:g}° / {spec.resolution_deg:g}° "
                f"({spec.beams_per_scan} beams), {spec.price_note}"
            ),
        )
    ax.set_xscale("log")
    ax.set_yticks(range(len(specs)), [s.name for s in specs])
    ax.set_ylim(-0.5, len(specs) - 0.5)
    ax.set_xlabel("detection range (m)")
    ax.set_title("Laser scanners: detection range")
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_quadrature(ax: Axes, a: ArrayLike, b: ArrayLike, t: ArrayLike | None = None) -> Axes:
    """Channels A and B of a quadrature encoder as step plots.

    Channel A is drawn at levels 0/1 with offset 1.5, channel B at 0/1 (quadrature
    encoders: Siegwart, Nourbakhsh & Scaramuzza 2011, ch. 4).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    a, b : sequence of {0, 1}
        Channel samples, same length.
    t : array_like, optional
        Sample times in s (default: the sample index).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax`` with 2 lines labelled "A" and "B".
    """
    _check_ax(ax)
    a_arr, b_arr = _same_1d(a, b, "a", "b")
    if t is None:
        t_arr = np.arange(a_arr.size, dtype=float)
        xlabel = "sample"
    else:
        t_arr, _ = _same_1d(t, a_arr, "t", "a")
        xlabel = "time (s)"
    ax.step(t_arr, a_arr + 1.5, where="post", label="A")
    ax.step(t_arr, b_arr, where="post", label="B")
    ax.set_yticks([0, 1, 1.5, 2.5], ["B=0", "B=1", "A=0", "A=1"])
    return _label(ax, xlabel, "channel level", "Quadrature encoder channels", "upper right")


def plot_calibration(
    ax: Axes,
    d: ArrayLike,
    reading: ArrayLike,
    fit: InfraredFit | None = None,
    *,
    ylabel: str = "reading (ADC counts)",
) -> Axes:
    """Calibration data (reading against ground-truth distance) and the fitted curve.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    d : array_like
        Ground-truth distances in m.
    reading : array_like
        Readings, same length.
    fit : InfraredFit, optional
        If given, the curve ``a / d² + c`` is drawn over the range of ``d > 0``.
    ylabel : str, optional
        Label of the reading axis (with its unit).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax`` with 1 line of markers (the data) plus 1 line for the fit.
    """
    _check_ax(ax)
    d_arr, r_arr = _same_1d(d, reading, "d", "reading")
    ax.plot(d_arr, r_arr, "o", markersize=3, alpha=0.6, label="measurements")
    if fit is not None:
        pos = d_arr[d_arr > 0]
        if pos.size == 0:
            raise ValueError("d must hold positive distances to draw the fit")
        grid = np.linspace(pos.min(), pos.max(), 200)
        ax.plot(
            grid,
            infrared_reading(grid, fit),
            "-",
            label=f"fit: {fit.a:.4g}/d² + {fit.c:.4g}",
        )
    return _label(ax, "distance d (m)", ylabel, "Calibration", "best")


def plot_range_model(
    ax: Axes,
    model: RangeModel,
    d: ArrayLike | None = None,
    z: ArrayLike | None = None,
    *,
    ylabel: str = "reading",
) -> Axes:
    """A windowed range model: mean ± standard deviation per window, raw data behind.

    As Prorok et al. (2010), Fig. 5: error bars show the standard deviation of the
    readings in each window; empty windows are not drawn.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    model : RangeModel
    d, z : array_like, optional
        The raw data (distances in m and readings) to draw as small dots; give both
        or neither.
    ylabel : str, optional
        Label of the reading axis (with its unit).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax`` with one errorbar container (``ax.containers``) and, with raw data,
        one more line.
    """
    _check_ax(ax)
    if not isinstance(model, RangeModel):
        raise ValueError(f"model must be a RangeModel (got {type(model).__name__})")
    if (d is None) != (z is None):
        raise ValueError("d and z must be given together (the raw data) or not at all")
    if d is not None and z is not None:
        d_arr, z_arr = _same_1d(d, z, "d", "z")
        ax.plot(d_arr, z_arr, ".", markersize=2, alpha=0.3, color="0.5", label="raw readings")
    full = model.count > 0
    ax.errorbar(
        model.centres[full],
        model.mean[full],
        yerr=model.std[full],
        fmt="o-",
        capsize=3,
        label="window mean ± std",
    )
    return _label(ax, "true distance (m)", ylabel, "Range model", "best")


def plot_residuals(
    ax: Axes, d: ArrayLike, residuals: ArrayLike, *, ylabel: str = "residual"
) -> Axes:
    """Residuals of a fit against distance, with the zero line and the RMS in the title.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    d : array_like
        Distances in m.
    residuals : array_like
        Residuals (measured minus model), same length, finite.
    ylabel : str, optional
        Label of the residual axis (with its unit).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax`` with 2 lines: the residuals (markers) and the zero line.
    """
    _check_ax(ax)
    d_arr, r_arr = _same_1d(d, residuals, "d", "residuals")
    ax.plot(d_arr, r_arr, "o", markersize=3, label="residuals")
    ax.axhline(0.0, color="k", linewidth=1)
    return _label(ax, "distance d (m)", ylabel, f"Residuals (RMS {rms(r_arr):.3g})", None)


def plot_density(
    ax: Axes, x: ArrayLike, p: ArrayLike, label: str | None = None, *, xlabel: str = "x"
) -> Axes:
    """A probability density curve ``p(x)``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    x : array_like
        Points (unit of the quantity).
    p : array_like
        Density values (1/unit), same length.
    label : str, optional
        Legend entry.
    xlabel : str, optional
        Label of the x axis (with its unit), default "x".

    Returns
    -------
    matplotlib.axes.Axes
        ``ax`` with one more line.
    """
    _check_ax(ax)
    x_arr, p_arr = _same_1d(x, p, "x", "p")
    ax.plot(x_arr, p_arr, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("density p(x)")
    if label is not None:
        ax.legend(loc="best")
    return ax
