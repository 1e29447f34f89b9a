"""Tests of robotsense.plotting: the book's figure style, and every plot function draws
into the given Axes and returns it.

Uses the Agg backend and Figures made without pyplot; the style tests restore
matplotlib's parameters, so no global state leaks between tests.
"""

import base64
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.container import ErrorbarContainer  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from robotsense import plotting  # noqa: E402
from robotsense.calibration import InfraredFit, windowed_range_model  # noqa: E402
from robotsense.plotting import (  # noqa: E402
    plot_calibration,
    plot_density,
    plot_lidar_specs,
    plot_quadrature,
    plot_range_model,
    plot_residuals,
)
from robotsense.sensors import LIDARS, quadrature_signals  # noqa: E402


@pytest.fixture
def ax():
    return Figure().add_subplot()


def test_plot_lidar_specs_one_line_per_scanner_log_axis(ax):
    assert plot_lidar_specs(ax) is ax
    assert len(ax.lines) == len(LIDARS)
    assert ax.get_xscale() == "log"
    assert "(m)" in ax.get_xlabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("Velodyne" in s and "3273 beams" in s for s in labels)
    # the Velodyne has no minimum range: drawn dashed from 1 cm
    assert ax.lines[2].get_linestyle() == "--"
    np.testing.assert_allclose(ax.lines[1].get_xdata(), [0.1, 30.0])


def test_plot_lidar_specs_subset(ax):
    plot_lidar_specs(ax, LIDARS[:1])
    assert len(ax.lines) == 1


def test_plot_quadrature_two_step_lines(ax):
    a, b = quadrature_signals([0, 1, 2, 3, 4, 3, 2])
    assert plot_quadrature(ax, a, b) is ax
    assert len(ax.lines) == 2
    assert ax.get_xlabel() == "sample"
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), a + 1.5)
    np.testing.assert_array_equal(ax.lines[1].get_ydata(), b)
    ax2 = Figure().add_subplot()
    plot_quadrature(ax2, a, b, t=np.arange(7) * 1e-3)
    assert ax2.get_xlabel() == "time (s)"


def test_plot_calibration_data_and_fit(ax):
    d = np.linspace(0.03, 0.25, 20)
    fit = InfraredFit(1.5, 30.0)
    assert plot_calibration(ax, d, 1.5 / d**2 + 30, fit) is ax
    assert len(ax.lines) == 2
    assert ax.lines[0].get_linestyle() == "None"  # the data are markers only
    assert "(m)" in ax.get_xlabel() and "ADC" in ax.get_ylabel()
    np.testing.assert_allclose(ax.lines[1].get_ydata()[0], 1.5 / 0.03**2 + 30)


def test_plot_calibration_without_fit(ax):
    plot_calibration(ax, [0.1, 0.2], [180.0, 67.5], ylabel="time of flight (s)")
    assert len(ax.lines) == 1 and ax.get_ylabel() == "time of flight (s)"


def test_plot_range_model_errorbars_and_raw(ax):
    d = np.array([0.0, 0.05, 0.1, 0.15, 0.35, 0.4])
    z = np.array([1.0, 3.0, 5.0, 5.0, 7.0, 9.0])
    model = windowed_range_model(d, z, 0.1)  # window [0.2, 0.3) is empty
    assert plot_range_model(ax, model, d, z, ylabel="range (m)") is ax
    bars = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert len(bars) == 1
    data_line = bars[0].lines[0]
    np.testing.assert_allclose(data_line.get_xdata(), [0.05, 0.15, 0.35])  # empty skipped
    raw = [ln for ln in ax.lines if ln.get_label() == "raw readings"]
    assert len(raw) == 1
    assert "(m)" in ax.get_xlabel() and ax.get_ylabel() == "range (m)"


def test_plot_range_model_without_raw(ax):
    model = windowed_range_model([0.0, 0.1], [1.0, 2.0], 0.05)
    plot_range_model(ax, model)
    assert len(ax.containers) == 1
    assert not [ln for ln in ax.lines if ln.get_label() == "raw readings"]


def test_plot_residuals_points_zero_line_rms_title(ax):
    assert plot_residuals(ax, [0.1, 0.2], [3.0, -4.0], ylabel="residual (counts)") is ax
    assert len(ax.lines) == 2
    assert "3.54" in ax.get_title()  # RMS sqrt(12.5)
    assert ax.get_ylabel() == "residual (counts)" and "(m)" in ax.get_xlabel()


def test_plot_density_adds_labelled_lines(ax):
    x = np.linspace(-3, 3, 50)
    plot_density(ax, x, np.exp(-(x**2) / 2), label="normal", xlabel="error a (m)")
    plot_density(ax, x, np.maximum(0, 1 - abs(x)), label="triangular", xlabel="error a (m)")
    assert len(ax.lines) == 2
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["normal", "triangular"]
    assert ax.get_xlabel() == "error a (m)" and "density" in ax.get_ylabel()


def test_plotting_validation(ax):
    with pytest.raises(ValueError, match="ax must be a matplotlib Axes"):
        plot_density(None, [0.0], [1.0])
    with pytest.raises(ValueError, match="x and p must have the same length"):
        plot_density(ax, [0.0, 1.0], [1.0])
    with pytest.raises(ValueError, match="a and b must have the same length"):
        plot_quadrature(ax, [0, 1], [0])
    with pytest.raises(ValueError, match="d and z must be given together"):
        plot_range_model(ax, windowed_range_model([0.0, 0.1], [1.0, 2.0], 0.05), d=[0.0])
    with pytest.raises(ValueError, match="model must be a RangeModel"):
        plot_range_model(ax, None)
    with pytest.raises(ValueError, match="lidars must be a non-empty sequence"):
        plot_lidar_specs(ax, [])
    with pytest.raises(ValueError, match="d and reading must have the same length"):
        plot_calibration(ax, [0.1], [1.0, 2.0])


def test_importing_robotsense_does_not_import_matplotlib():
    code = (
        "import sys, robotsense, robotsense.sensors, robotsense.calibration, "
        "robotsense.distributions; print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_plotting_module_does_not_use_pyplot():
    code = "import sys, robotsense.plotting; print('matplotlib.pyplot' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_plot_calibration_fit_needs_positive_distances(ax):
    with pytest.raises(ValueError, match="d must hold positive distances"):
        plot_calibration(ax, [0.0, 0.0], [1.0, 2.0], InfraredFit(1.0, 0.0))
    with pytest.raises(ValueError, match="t and a must have the same length"):
        plot_quadrature(ax, [0, 1], [0, 0], t=[0.0])


# --------------------------------------------------------------------------- the style
def png_chunks(data: bytes) -> dict[bytes, list[bytes]]:
    """The chunks of a PNG file by type."""
    import struct

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks: dict[bytes, list[bytes]] = {}
    pos = 8
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        chunks.setdefault(kind, []).append(data[pos + 8 : pos + 8 + length])
        pos += 12 + length
    return chunks


def test_figsize_fills_the_text_column_or_the_full_width():
    assert plotting.TEXT_WIDTH_IN * plotting.CSS_PX_PER_INCH == plotting.TEXT_WIDTH_PX
    assert plotting.FULL_WIDTH_IN * plotting.CSS_PX_PER_INCH == plotting.FULL_WIDTH_PX
    assert plotting.figsize() == pytest.approx((7.0, 7.0 * 0.45))
    assert plotting.figsize("full", 0.5) == pytest.approx((9.5, 4.75))
    assert plotting.figsize(0.5, 1.0) == pytest.approx((3.5, 3.5))
    assert plotting.PNG_DPI == 2 * plotting.CSS_PX_PER_INCH  # hi-DPI: 2 image px per screen px


@pytest.mark.parametrize(
    ("width", "aspect", "message"),
    [
        ("margin", 0.5, "width must be 'text', 'full' or a fraction"),
        (1.5, 0.5, r"must be in \(0, 1\]"),
        (0.0, 0.5, r"must be in \(0, 1\]"),
        ("text", 0.0, "aspect must be > 0"),
        ("text", float("nan"), "aspect must be > 0"),
    ],
)
def test_figsize_rejects_bad_sizes(width, aspect, message):
    with pytest.raises(ValueError, match=message):
        plotting.figsize(width, aspect)


def test_book_rcparams_are_valid_matplotlib_parameters_with_legible_fonts():
    params = plotting.book_rcparams()
    with matplotlib.rc_context(params):  # raises on an unknown key or a bad value
        assert matplotlib.rcParams["savefig.dpi"] == plotting.PNG_DPI
        assert matplotlib.rcParams["figure.figsize"] == pytest.approx(plotting.figsize())
        fig = Figure()
        ax = fig.add_subplot()
        ax.plot([0, 1])
        ax.legend(["a line"])
        assert plotting.smallest_font_pt(fig) == plotting.SMALL_FONT_PT
    # 9 pt at 96/72 px per pt: 12 px on screen, above the 9 px the browser test asks for
    assert plotting.SMALL_FONT_PT * plotting.CSS_PX_PER_INCH / 72 >= 9


def test_smallest_font_counts_drawn_text_only():
    fig = Figure()
    ax = fig.add_subplot()
    ax.plot([0, 1])
    ax.tick_params(labelsize=7)
    assert plotting.smallest_font_pt(fig) == 7
    ax.axis("off")  # the tick labels are no longer drawn
    ax.text(0.5, 0.5, "a box", fontsize=11)
    ax.text(0.5, 0.2, "hidden", fontsize=5, visible=False)
    ax.set_title("")
    assert plotting.smallest_font_pt(fig) == 11
    assert plotting.smallest_font_pt(Figure()) == float("inf")


def test_figure_png_is_hi_dpi_shown_at_half_size_and_records_its_smallest_font():
    with matplotlib.rc_context(plotting.book_rcparams()):
        fig = Figure(figsize=plotting.figsize("text", 0.4))
        ax = fig.add_subplot()
        ax.plot([0, 1], [0, 1])
        ax.set_xlabel("distance (m)")
        ax.legend(["line"], fontsize=8)
        data, meta = plotting.figure_png(fig)
    raw = base64.b64decode(data)
    chunks = png_chunks(raw)
    width_px = int.from_bytes(chunks[b"IHDR"][0][:4], "big")
    ppm = int.from_bytes(chunks[b"pHYs"][0][:4], "big")
    assert ppm * 0.0254 == pytest.approx(plotting.PNG_DPI, abs=0.5)
    assert meta == {"width": round(width_px / 2)}
    # cropped to its content, the figure stays within a few pixels of the text column
    assert abs(meta["width"] - plotting.TEXT_WIDTH_PX) <= 8
    texts = dict(t.split(b"\x00", 1) for t in chunks[b"tEXt"])
    assert float(texts[plotting.MIN_FONT_KEY.encode()]) == 8


def test_figure_png_of_an_empty_figure_is_nothing():
    assert plotting.figure_png(Figure()) is None


class FakeFormatter:
    def __init__(self):
        self.types = {}

    def for_type(self, cls, func):
        self.types[cls] = func

    def pop(self, cls, default=None):
        return self.types.pop(cls, default)


class FakeShell:
    def __init__(self):
        mimes = ("image/png", "image/svg+xml", "application/pdf", "image/jpeg")
        self.display_formatter = type("DF", (), {"formatters": {m: FakeFormatter() for m in mimes}})


def test_use_book_style_sets_parameters_and_one_png_formatter():
    shell = FakeShell()
    formatters = shell.display_formatter.formatters
    formatters["image/svg+xml"].for_type(Figure, print)
    with matplotlib.rc_context():
        plotting.use_book_style(shell)
        assert matplotlib.rcParams["font.size"] == plotting.FONT_PT
        assert matplotlib.rcParams["xtick.labelsize"] == plotting.SMALL_FONT_PT
        assert matplotlib.rcParams["figure.constrained_layout.use"]
    assert formatters["image/png"].types[Figure] is plotting.figure_png
    assert Figure not in formatters["image/svg+xml"].types  # one output per figure


def test_use_book_style_outside_ipython_sets_the_parameters_only():
    code = (
        "import matplotlib; matplotlib.use('Agg'); import matplotlib as mpl, sys; "
        "from robotsense import plotting; plotting.use_book_style(); "
        "print(int(mpl.rcParams['savefig.dpi']), 'matplotlib.pyplot' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [str(plotting.PNG_DPI), "False"]


# --------------------------------------------------------------------------- legend_below
def test_legend_below_sits_under_the_x_label_inside_the_figure():
    with matplotlib.rc_context(plotting.book_rcparams()):
        fig = Figure(figsize=plotting.figsize("text", 0.45))
        axes = fig.subplots(1, 2)
        for ax in axes:
            for k in range(4):
                ax.plot([0, 1], [0, k], label=f"line {k}")
            ax.set_xlabel("x (m)")
        legend = plotting.legend_below(axes[0])
        fig.draw_without_rendering()
        renderer = fig._get_renderer()
        box = legend.get_window_extent(renderer)
        x_texts = axes[0].xaxis.get_tightbbox(renderer)
        assert box.y1 < x_texts.y0, "the legend overlaps the tick labels or the x label"
        assert box.y0 >= -1 and box.x0 >= -1 and box.x1 <= fig.bbox.x1 + 1, "legend cut off"
        assert abs(axes[0].bbox.y0 - axes[1].bbox.y0) < 1, "the row lost its common bottom"
        assert len(legend.get_texts()) == 4


def test_legend_below_rejects_its_own_placement_arguments(ax):
    ax.plot([0, 1], label="a")
    with pytest.raises(ValueError, match="loc is set by legend_below"):
        plotting.legend_below(ax, loc="upper left")
    with pytest.raises(ValueError, match="gap_pt must be >= 0"):
        plotting.legend_below(ax, gap_pt=-1)
