"""The text of the reports: one HTML page template, one way to embed a figure, HTML and
markdown tables, notes.

Figures are embedded as base64 PNG (a report is one file that opens anywhere) and written
beside it as PNG and PDF."""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from string import Template

import numpy as np

PAGE = Template("""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>$title</title>
<style>body{font-family:sans-serif;max-width:${width}px;margin:2em auto;color:#222}
table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #bbb;padding:4px 8px}
img{max-width:100%}figure{margin:1.5em 0}pre{background:#f4f4f4;padding:1em;
overflow:auto;font-size:80%}</style></head><body>
$body
</body></html>
""")


def page(title: str, body: str, width: int = 1000) -> str:
    """A whole report page around ``body`` (HTML)."""
    return PAGE.substitute(title=html.escape(title), body=body, width=width)


def save_figures(figs: dict, out: Path, dpi: int = 130, tight: bool = False) -> dict[str, str]:
    """Write each figure of ``figs`` (name -> matplotlib figure) to ``out`` as PNG and PDF,
    close it, and return its PNG as base64 for `figure`."""
    import matplotlib.pyplot as plt  # the tables above need no plotting stack

    png = {}
    for name, fig in figs.items():
        if tight:
            fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        (out / f"{name}.png").write_bytes(buf.getvalue())
        fig.savefig(out / f"{name}.pdf")
        png[name] = base64.b64encode(buf.getvalue()).decode()
        plt.close(fig)
    return png


def figure(name: str, png_base64: str, caption: str | None = None) -> str:
    """An embedded figure, with its caption (plain text) if it has one."""
    cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
    return f"<figure><img src='data:image/png;base64,{png_base64}' alt='{name}'>{cap}</figure>"


def note(inner_html: str) -> str:
    """A highlighted paragraph: what a reader must not miss (a warning, points left out)."""
    return ("<p style='background:#fff6e0;border:1px solid #d9a400;padding:8px'>"
            f"{inner_html}</p>")


def fmt(v) -> str:
    """A table cell's value: floats to 4 digits, intervals as [lo, hi]."""
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(f"{float(x):.3g}" for x in v) + "]"
    if v is None:
        return "needs >= 2 legs"
    return str(v)


def num(v) -> str:
    """A number to 3 digits, or n/a."""
    return "n/a" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.3g}"


def interval(v) -> str:
    """A 95 % interval, or a dash where there is none."""
    return f"[{fmt(v[0])}, {fmt(v[1])}]" if v else "–"


def table(head: list[str], rows: list[list]) -> str:
    """A table of ``rows`` under ``head`` (cells as text: strings as they are, others
    `fmt`)."""
    if not rows:
        return "<p>none (no group with two or more points)</p>"
    th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c if isinstance(c, str) else fmt(c))}"
                                    "</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def markdown_table(head: list[str], rows: list[list[str]]) -> list[str]:
    """The lines of a markdown table of ``rows`` (strings) under ``head``."""
    return (["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
            + ["| " + " | ".join(r) + " |" for r in rows])
