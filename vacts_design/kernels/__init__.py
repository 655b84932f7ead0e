"""The compiled kernels under the model: numba functions, their parameter packing, the
ahead-of-time build and the dispatch between the ahead-of-time module and the JIT.

- :mod:`~vacts_design.kernels.packing` — parameter and result rows of the tension kernel, and
  the constants the model and the kernel share (plain numpy).
- :mod:`~vacts_design.kernels.tension_search` — single-cable tension intervals of a batch (numba).
- :mod:`~vacts_design.kernels.box_ls` — certified box least squares of the outside margin (numba).
- :mod:`~vacts_design.kernels.dispatch` — the one way in: ahead-of-time module or JIT, array checks.
- :mod:`~vacts_design.kernels.aot` — builds the module (``python -m vacts_design.kernels.aot``).
"""
