"""``postprocess.plots``: TrueType fonts, the layout check, error bars, Ym.png, convergence plots.

No runs: synthetic data. The layout check itself is tested on figures that are wrong on
purpose (it must report them) as well as on the ones the code draws (it must not).
"""

import re

import numpy as np
import pytest

from postprocess import plots

FONT_SUBTYPES = {"Type1", "Type3", "TrueType", "Type0", "CIDFontType0", "CIDFontType2"}


def pdf_font_types(path) -> set[str]:
    """The font subtypes a PDF embeds (matplotlib writes its font dictionaries uncompressed)."""
    found = re.findall(rb"/Subtype\s*/(\w+)", open(path, "rb").read())
    return {m.decode() for m in found} & FONT_SUBTYPES


def test_pdfs_embed_truetype_not_type3(tmp_path):
    plt = plots.pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1], label=r"$\alpha$ = 1.5 rad/s$^2$, $\mathcal{E}$ = 0.118, Ω")
    ax.set_xlabel(r"$\Omega$ [rad/s]")
    ax.legend()
    pdf = plots.save(fig, tmp_path / "f")[1]
    types = pdf_font_types(pdf)
    assert "Type3" not in types and types & {"TrueType", "Type0", "CIDFontType2"}, types
    # and what matplotlib does without it: the check can fail
    with plt.rc_context({"pdf.fonttype": 3}):
        fig3, ax3 = plt.subplots()
        ax3.set_xlabel("t [s]")
        fig3.savefig(tmp_path / "g.pdf")
    assert "Type3" in pdf_font_types(tmp_path / "g.pdf")


def test_layout_problems_reports_overlaps_cut_texts_and_covered_data():
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1], [0, 1], label="data")
    assert plots.layout_problems(fig) == []
    ax.legend(loc="center")  # over the diagonal
    assert any("covers 'data'" in p for p in plots.layout_problems(fig))
    ax.get_legend().remove()
    fig3, ax3 = plt.subplots(figsize=(4, 3))  # an error bar (a LineCollection) under a legend
    ax3.errorbar([0.1, 0.9], [0.5, 0.5], yerr=[[0.45, 0.0], [0.45, 0.0]], fmt="o", label="e")
    ax3.set_ylim(0, 1)
    ax3.legend(loc="upper left")
    assert any("covers" in p for p in plots.layout_problems(fig3))
    ax.text(0.5, 0.5, "one text")
    ax.text(0.52, 0.5, "another text")
    assert any("overlaps" in p for p in plots.layout_problems(fig))
    fig2, ax2 = plt.subplots(figsize=(2, 2))
    ax2.set_title("a title far too long for a figure two inches wide, which cuts it off")
    assert any("cut off" in p for p in plots.layout_problems(fig2))
    plt.close("all")


def test_layout_check_takes_an_error_bar_with_a_gap():
    """A NaN point (no threshold found there) leaves an empty error-bar segment."""
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(4, 3))
    nan = float("nan")
    ax.errorbar([1, 2], [nan, 3], yerr=[[nan, 1], [nan, 1]], fmt="o-", label="x")
    ax.legend(loc="lower right")
    assert plots.layout_problems(fig) == []
    plt.close(fig)


@pytest.mark.parametrize(
    "value, error, text",
    [
        (8.263472808755887, 0.0123, "8.263 ± 0.013"),  # (an error bar rounds up)
        (8.263472808755887, 0.004, "8.263 ± 0.004"),
        (8.263472808755887, 0.07, "8.26 ± 0.07"),
        (37.6, 1.3, "37.6 ± 1.3"),
        (312.4, 6.5, "312 ± 7"),
        (8.263472808755887, None, "8.263 (no error estimate)"),
    ],
)
def test_headline_numbers_carry_their_error_bars(value, error, text):
    assert plots.value_with_error(value, error) == text


def _columns():
    t = np.linspace(0.0, 3.0, 301)
    return {"t": t, "Omega": 5.0 + 3.0 * t, "Ym": -0.4 * np.tanh(3.0 * (t - 2.0)) - 0.0}


def test_ym_plot_of_an_arch_marks_t_snap_not_the_onset_lines():
    arch = plots.midpoint_deflection_figure(_columns(), "arch", {"t_snap": 2.0, "snapped": True})
    a, b = arch.axes
    assert not [ln for ln in b.get_lines() if np.allclose(ln.get_ydata(), 0.15)]
    snap = [ln for ln in b.get_lines() if np.allclose(ln.get_xdata(), 2.0)]
    assert snap and "snap, t = 2.000 s" in [t.get_text() for t in b.get_legend().get_texts()]
    assert plots.layout_problems(arch) == []
    onset = {"Omega_c": 10.0, "t_c": 1.7, "direction": -1, "C_c": 8.0, "onset": "buckling"}
    cant = plots.midpoint_deflection_figure(_columns(), "cantilever", onset)
    assert [ln for ln in cant.axes[1].get_lines() if np.allclose(ln.get_ydata(), 0.15)]
    assert plots.layout_problems(cant) == []


@pytest.mark.parametrize("spatial", [True, False])
def test_convergence_title_is_two_lines_and_fits(tmp_path, spatial):
    x = np.array([4, 8, 16, 32]) if spatial else np.array([4e-3, 2e-3, 1e-3])
    err = 1e-2 * (4 / x) ** 4 if spatial else 3.0 * x**2
    title = (
        "mesh convergence of Ym at Δt = 0.001 s; reference: Richardson from 32 elements and "
        "the two coarser"
        if spatial
        else "time-step convergence of Ym at N = 16; reference: the finest level (dt = 0.001 s)"
    )
    shown = plots.plot_convergence(
        x[:-1] if spatial else x,
        err[:-1] if spatial else err,
        4.0 if spatial else 2.0,
        spatial,
        "Ym",
        "1",
        tmp_path / "c",
        note="orders circular: the reference assumes p = 4.00" if spatial else "",
        title=title,
    )
    assert shown["title"].count("\n") <= 1
    assert shown["layout"] == [], shown["layout"]
    assert "Type3" not in pdf_font_types(shown["files"][1])
