"""Figures, the HTML report and the interactive explorer of a run directory.

- :mod:`~vacts_design.report.table` — the results table column by column, on integer codes.
- :mod:`~vacts_design.report.figures` — matplotlib figures (line, heatmap, the four spaces).
- :mod:`~vacts_design.report.html` — ``build_report(run_dir)``: figures + ``report.html``.
- :mod:`~vacts_design.report.explore` — ``build_explorer(run_dir)``: ``explore.html``.
- :mod:`~vacts_design.report.page` — the house style (Jinja2 templates in ``templates/``).
"""
