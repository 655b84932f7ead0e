"""The foundation every layer may import: the error hierarchy and coded text columns.

- :mod:`~vacts_design.base.errors` — ``VactsError`` and its subclasses; the one-line
  ``FILE: key.path: expected X, got Y`` messages.
- :mod:`~vacts_design.base.coded` — ``Coded(codes, labels)``: text columns as integer codes.
"""
