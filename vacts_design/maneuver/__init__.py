"""Maneuvers: the paper's controller (Sec. III) in closed loop around a multibody plant with
winches and slack cables, the resize experiment of Sec. V, and the wrench margin along a
trajectory (``vacts simulate``; ``docs/ARCHITECTURE.md``, ``docs/STUDIES.md``)."""
