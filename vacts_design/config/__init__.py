"""Configuration: safe YAML, the system schema and its defaults, key paths and ``--set``.

Pure data in, plain normalized ``dict`` out; nothing here knows the model.

- :mod:`~vacts_design.config.paths` — key paths ``a.b[0].c``, ``[*]`` wildcards: get, set, expand.
- :mod:`~vacts_design.config.schema` — the system schema, defaults and cross-field rules
  (``validate_system``); no file access.
- :mod:`~vacts_design.config.yamlio` — the strict safe YAML loader (size, depth and alias limits).
- :mod:`~vacts_design.config.overrides` — ``PATH=VALUE`` parsing and ``override_system``.
- :mod:`~vacts_design.config.loading` — ``load_system(path, overrides)``: file → validated dict.
- :mod:`~vacts_design.config.units` — the unit of every key path and result column.
"""
