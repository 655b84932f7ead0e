"""The foundation every layer may import: the error hierarchy, coded text columns, the progress bar.

- :mod:`~vacts_design.base.errors` — ``VactsError`` and its subclasses; the one-line
  ``FILE: key.path: expected X, got Y`` messages.
- :mod:`~vacts_design.base.coded` — ``Coded(codes, labels)``: text columns as integer codes.
- :mod:`~vacts_design.base.progress` — the progress bar of long commands (tqdm on stderr).
"""
