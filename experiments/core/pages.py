"""Helpers shared by the experiment reports: PDF pages of text, tables and figures (matplotlib only)."""
from __future__ import annotations

import subprocess
import textwrap
from pathlib import Path

import matplotlib

from .paths import ROOT

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402

A4_PORTRAIT_IN = (8.27, 11.69)
A4_LANDSCAPE_IN = (11.69, 8.27)


def git_commit(root: Path = ROOT) -> str:
    """The commit the working tree is at, marked if it has uncommitted changes."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return f"{rev} (with uncommitted changes)" if dirty else rev


def sensor_line(inst, readers: str) -> str:
    """What the controllers see, from the plant's instrumentation (``plant.instrumentation.sensors.Instrumentation``);
    ``readers``: who reads the sensors, in the report's words."""
    if inst.ideal:
        return ("Sensors: ideal (every controller and loop reads the true values: the BSM1 ideal case, not what a "
                "real controller sees).")
    seed = ""
    if inst.noisy:
        official = inst.noise_source == "official"
        seed = (" (read from each run's start: every controller meets the same noise)" if official
                else " (seeded by the run's seed: every controller of a seed meets the same noise)")
    return f"Sensors ({readers}): {inst.describe()}{seed}."


def save_figure(fig, fig_dir: Path, name: str) -> list[Path]:
    """Write ``name``.png (150 dpi) and the vector ``name``.pdf; returns both paths."""
    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = [fig_dir / f"{name}.png", fig_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=150)
    fig.savefig(paths[1])
    return paths


def add_figure_pages(pdf: PdfPages, figs) -> None:
    """One page per figure (vector), then close the figures."""
    for fig in (figs.values() if isinstance(figs, dict) else figs):
        pdf.savefig(fig)
        plt.close(fig)


def page_title(fig, x: float, y: float, title: str, fontsize: float = 14.0, min_fontsize: float = 9.0):
    """A page's bold title at (x, y) (figure fractions, top-aligned), in a smaller font where it would
    run past the page's right margin (as far from the edge as ``x``); below ``min_fontsize`` pt it
    wraps onto a second line instead."""
    text = fig.text(x, y, title, fontsize=fontsize, weight="bold", va="top")
    renderer = fig.canvas.get_renderer()
    room_px = (1 - 2 * x) * fig.bbox.width
    while text.get_window_extent(renderer).width > room_px and fontsize > min_fontsize:
        fontsize -= 0.5
        text.set_fontsize(fontsize)
    width_px = text.get_window_extent(renderer).width
    if width_px > room_px:
        text.set_text("\n".join(textwrap.wrap(title, int(len(title) * room_px / width_px))))
    return text


def text_page(pdf: PdfPages, title: str, sections: list[tuple[str, str | list[str]]],
              width_chars: int = 95, fontsize: float = 9.5) -> None:
    """One A4 page: a title, then sections (heading, paragraph or list of bullet points).

    Text that does not fit goes on a continuation page, so nothing is cut off.
    """
    def layout(fs, width):
        lines: list[tuple[str, str]] = []  # (kind, text)
        for heading, body in sections:
            if heading:
                for w in textwrap.wrap(heading, int(width * 0.85)):
                    lines.append(("heading", w))
            items = body if isinstance(body, list) else [body]
            for item in items:
                bullet = isinstance(body, list)
                wrapped = textwrap.wrap(item, width - (3 if bullet else 0)) or [""]
                for k, w in enumerate(wrapped):
                    prefix = ("-  " if k == 0 else "   ") if bullet else ""
                    lines.append(("body", prefix + w))
            lines.append(("gap", ""))
        return lines, int((11.69 - 1.8) * 72 / (fs * 1.45))

    lines, per_page = layout(fontsize, width_chars)
    base_fs, base_width = fontsize, width_chars
    while per_page < len(lines) <= 1.2 * per_page and fontsize > 0.85 * base_fs:
        fontsize -= 0.2  # a little smaller rather than a page with a few orphan lines
        width_chars = int(base_width * base_fs / fontsize)
        lines, per_page = layout(fontsize, width_chars)
    pages = [lines[i:i + per_page] for i in range(0, len(lines), per_page)] or [[]]
    for p, chunk in enumerate(pages):
        fig = plt.figure(figsize=A4_PORTRAIT_IN)
        page_title(fig, 0.08, 0.955, title + (" (continued)" if p else ""))
        y = 0.915
        step = fontsize * 1.45 / 72 / 11.69
        for kind, text in chunk:
            if kind == "heading":
                fig.text(0.08, y, text, fontsize=fontsize + 1.5, weight="bold", va="top")
            elif kind == "body":
                fig.text(0.08, y, text, fontsize=fontsize, va="top", family="DejaVu Sans Mono"
                         if text.startswith("  |") else None)
            y -= step
        pdf.savefig(fig)
        plt.close(fig)


def table_page(pdf: PdfPages, title: str, columns: list[str], rows: list[list[str]],
               notes: list[str] = (), landscape: bool = True, fontsize: float = 8.0,
               first_col_width: float = 0.12, col_widths: list[float] | None = None) -> None:
    """One page with a table (strings already formatted) and notes under it.

    Column widths (fractions of the page width): ``col_widths``, or ``first_col_width`` for the
    first and the rest shared equally.
    """
    fig = plt.figure(figsize=A4_LANDSCAPE_IN if landscape else A4_PORTRAIT_IN)
    page_title(fig, 0.05, 0.95, title)
    ax = fig.add_axes([0.04, 0.35, 0.92, 0.55])
    ax.axis("off")
    if col_widths is None:
        rest = (1.0 - first_col_width) / max(len(columns) - 1, 1)
        col_widths = [first_col_width] + [rest] * (len(columns) - 1)
    tab = ax.table(cellText=rows, colLabels=columns, loc="upper center", cellLoc="center",
                   colWidths=col_widths)
    tab.auto_set_font_size(False)
    tab.set_fontsize(fontsize)
    tab.scale(1.0, 1.6)
    for (r, _), cell in tab.get_celld().items():
        if r == 0:
            cell.set_text_props(weight="bold")
            cell.set_height(cell.get_height() * 1.8)
    y = 0.3
    for note in notes:
        for k, w in enumerate(textwrap.wrap(note, 150)):
            fig.text(0.05, y, ("-  " if k == 0 else "   ") + w, fontsize=8.5, va="top")
            y -= 0.022
    pdf.savefig(fig)
    plt.close(fig)


def markdown_table(columns: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of strings (a '|' in a cell is escaped)."""
    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|").replace("\n", " ") for c in cells) + " |"
    return "\n".join([line(columns), line(["---"] * len(columns)), *(line(r) for r in rows)])


def docs_table(out_dir: Path, study: str, sections: list[tuple[str, list[str], list[list[str]]]],
               command: str = "", notes: list[str] = ()) -> Path:
    """Write ``<out_dir>/data/<study>/table.md``: the study's tables as the documentation shows them
    (``docs/hooks.py`` puts the main job's file into the study's page), from the same rows as the
    PDF, with the command and commit that made them. ``sections``: (heading, columns, rows)."""
    from plant.infrastructure.files import atomic_write_text
    parts = [f"*Generated by `{command or 'python -m experiments.' + study}` at commit {git_commit()} from the "
             "stored runs.*", ""]
    for heading, columns, rows in sections:
        if heading:
            parts += [f"**{heading}**", ""]
        parts += [markdown_table(columns, rows), ""]
    parts += [f"- {n}" for n in notes]
    path = Path(out_dir) / "data" / study / "table.md"
    atomic_write_text(path, "\n".join(parts).rstrip() + "\n")
    return path


__all__ = ["PdfPages", "add_figure_pages", "git_commit", "save_figure", "text_page", "table_page", "plt",
           "markdown_table", "docs_table"]
