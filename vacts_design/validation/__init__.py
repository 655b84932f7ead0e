"""Cross-validation of the fast paths against independent oracles (qhull, BVLS, the LP path).

A tool for checking the model, not part of it: ``python -m vacts_design.validation.crossval``.
"""
