"""The report pages' layout: nothing runs off the page."""
import matplotlib.pyplot as plt

from experiments.core.pages import A4_PORTRAIT_IN, page_title

LONG = "Controller comparison: fixed, operator, ITPI, economic NMPC (continued)"


def _right_edge_px(fig, text) -> float:
    return text.get_window_extent(fig.canvas.get_renderer()).x1


def test_a_title_too_long_for_the_page_shrinks_to_end_inside_the_right_margin():
    fig = plt.figure(figsize=A4_PORTRAIT_IN)
    try:
        plain = fig.text(0.08, 0.955, LONG, fontsize=14, weight="bold", va="top")
        assert _right_edge_px(fig, plain) > 0.92 * fig.bbox.width  # the case: at 14 pt it runs past the margin
        plain.remove()
        title = page_title(fig, 0.08, 0.955, LONG)
        assert _right_edge_px(fig, title) <= 0.92 * fig.bbox.width + 0.5
        assert 9.0 <= title.get_fontsize() < 14 and title.get_text() == LONG
    finally:
        plt.close(fig)


def test_a_short_title_keeps_its_size_and_a_very_long_one_wraps_inside_the_margin():
    fig = plt.figure(figsize=A4_PORTRAIT_IN)
    try:
        assert page_title(fig, 0.08, 0.955, "Scenarios").get_fontsize() == 14
        very_long = " ".join([LONG] * 3)
        title = page_title(fig, 0.08, 0.9, very_long)
        assert "\n" in title.get_text() and _right_edge_px(fig, title) <= 0.92 * fig.bbox.width + 0.5
    finally:
        plt.close(fig)
