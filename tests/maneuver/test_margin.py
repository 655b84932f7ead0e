"""γ along the trajectory against evaluate_point of the same instantaneous design."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support import shipped_config
from vacts_design.config.paths import set_path
from vacts_design.maneuver.margin import margin_along
from vacts_design.model.pipeline import evaluate_point


def fake_log(N=2, T=3, m=3):
    """A log of the prototype with cables tilted and the payload accelerating."""
    rng = np.random.default_rng(0)
    az = np.broadcast_to([0.0, 120.0, -120.0], (N, T, m)) + rng.normal(size=(N, T, m))
    inc = 40.0 + 3 * rng.normal(size=(N, T, m))
    return {
        "azimuth": az,
        "inclination": inc,
        "cable_distance": np.full((N, T, m), 1.2),
        "payload_mass": np.array([0.67, 0.7])[:N],
        "payload_acceleration": rng.normal(size=(N, T, 3)),
        "external_force": rng.normal(size=(N, 3)) * 0.3,
    }


@pytest.mark.parametrize("task", [None, [[-0.5, 0.5], [0.0, 0.0], [-0.2, 0.1]]])
def test_margin_along_equals_evaluate_point_of_each_instant(task):
    system = shipped_config("prototype.yaml")
    if task is not None:
        system = set_path(system, "task.external_wrench", task)
    log = fake_log()
    g = margin_along(system, log)
    for r in range(2):
        for k in range(3):
            ov = {"payload.mass": float(log["payload_mass"][r])}
            for i in range(3):
                ov[f"cables[{i}].azimuth"] = float(log["azimuth"][r, k, i])
                ov[f"cables[{i}].inclination"] = float(log["inclination"][r, k, i])
            qs = evaluate_point(system, ov)
            assert g["capacity_margin"][r, k] == pytest.approx(qs.capacity_margin[0], abs=1e-9)
            np.testing.assert_allclose(g["tension_max"][r, k], qs.tension.hi[0], atol=1e-9)
            # dynamic: the task set shifted by f_e − m_p ẍ_p
            shift = (
                log["external_force"][r]
                - log["payload_mass"][r] * log["payload_acceleration"][r, k]
            )
            if task is None:
                dyn_task = [shift.tolist()]
            else:
                dyn_task = (np.asarray(task) + shift[:, None]).tolist()
            dyn = evaluate_point(set_path(system, "task.external_wrench", dyn_task), ov)
            assert g["capacity_margin_dynamic"][r, k] == pytest.approx(
                dyn.capacity_margin[0], abs=1e-9
            )


def test_at_the_nominal_configuration_gamma_is_vacts_points():
    system = shipped_config("prototype.yaml")
    log = {
        "azimuth": np.array([[[0.0, 120.0, -120.0]]]),
        "inclination": np.full((1, 1, 3), 40.0),
        "cable_distance": np.ones((1, 1, 3)),
        "payload_mass": np.array([0.67]),
        "payload_acceleration": np.zeros((1, 1, 3)),
        "external_force": np.zeros((1, 3)),
    }
    g = margin_along(system, log)
    ref = evaluate_point(system).capacity_margin[0]
    assert ref == pytest.approx(2.5428, abs=1e-4)  # `vacts point configs/prototype.yaml`
    assert g["capacity_margin"][0, 0] == pytest.approx(ref, abs=1e-12)
    assert g["capacity_margin_dynamic"][0, 0] == pytest.approx(ref, abs=1e-12)
