"""The paper's model, pure and batched (no file access): arrays carry a leading axis of designs.

Equation numbers are those of Li, Erskine, Caro, Chriette, RA-L 2020.

- :mod:`~vacts_design.model.geometry` — cable direction (eq. 1's u_i), C_i (eq. 8), rotations.
- :mod:`~vacts_design.model.propellers` — propeller layouts → allocation matrix (eq. 29).
- :mod:`~vacts_design.model.thrust` — thrust window of a multirotor for a required moment (eq. 33).
- :mod:`~vacts_design.model.winch` — cable exit point and winch torque (eqs. 18-19).
- :mod:`~vacts_design.model.statics` — thrust vector, attitude, propeller moment (eqs. 20-21).
- :mod:`~vacts_design.model.tension` — tension interval of each cable (the tension space T).
- :mod:`~vacts_design.model.wrench` — wrench matrix W (eq. 16), required wrench set, zonotope.
- :mod:`~vacts_design.model.margin` — capacity margin γ of the zonotope W_a.
- :mod:`~vacts_design.model.polytope_margin` — γ of a general polytope W_a (coupled cable pairs).
- :mod:`~vacts_design.model.kinematics` — loop closure, A, B, J, manipulability (eqs. 1-11, 34-35).
- :mod:`~vacts_design.model.dynamics` — M_p, c, W⁺, U, M_q, d, D_q, G_q (eqs. 12-26).
- :mod:`~vacts_design.model.system` — normalized config dict (+ overrides) → batched arrays.
- :mod:`~vacts_design.model.pipeline` — ``evaluate_batch`` / ``evaluate_point``: the four spaces.
"""
