"""Design optimisation on the batched core: ``vacts optimize STUDY``.

- :mod:`.spec` — the ``optimize:`` section of a study file (variables, objectives,
  constraints, method, budget, seed, fronts), validated before anything is computed; the
  problems it poses (one per grid point of the study's ``sweep``, architecture and
  combination of ``choices``).
- :mod:`.evaluate` — whole generations of many problems through one
  :func:`~vacts_design.model.pipeline.evaluate_batch` call.
- :mod:`.engines` — scipy's differential evolution (stepped one generation at a time), the
  bounded batched polish, pymoo's NSGA-II and scrambled Sobol sampling, driven in lockstep.
- :mod:`.run` — the run directory, checkpoints, ``--resume``, outputs.
- :mod:`.figures`, :mod:`.report` — figures and ``report.html``.
"""
