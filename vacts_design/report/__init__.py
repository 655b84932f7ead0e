"""Figures and the HTML report of a run directory.

- :mod:`~vacts_design.report.figures` — matplotlib figures (line, heatmap, the four spaces).
- :mod:`~vacts_design.report.html` — ``build_report(run_dir)``: figures + ``report.html``.
"""
