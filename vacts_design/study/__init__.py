"""Design studies: study files and grids, the runner, run directories, worker pools, provenance.

- :mod:`~vacts_design.study.spec` — study files: schema, sweep axes, grids (``load_study``).
- :mod:`~vacts_design.study.runner` — ``run_study``: chunks through the batched model, resume.
- :mod:`~vacts_design.study.storage` — run directories, atomic chunks, manifests, locks.
- :mod:`~vacts_design.study.pool` — forked worker processes; ``tune_malloc``.
- :mod:`~vacts_design.study.provenance` — versions, git revision, timings of a run.
"""
