"""The maneuver report's explanations say what the numbers they quote come from."""

from __future__ import annotations

import numpy as np

from vacts_design.maneuver.report import _comparison, _saturation_story


def _inputs(disturbances):
    ts = {  # no cable length targeted: no quintic against the limit
        "time": np.array([0.0, 0.02, 0.04]),
        "winch_speed_desired": np.zeros((3, 3)),
        "winch_speed": np.zeros((1, 3, 3)),
    }
    stats = {
        "runs": [
            {
                "run": 0,
                "winch_saturated_fraction": [0.0, 0.0, 0.0],
                "payload_error_mean_cm": [6.48, -5.37, 6.37],
                "external_force_N": [0.45, -0.36, 0.27],
                "payload_mass_kg": 0.6716,
            }
        ]
    }
    study = {"controller": {"moment_feedforward": False}, "disturbances": disturbances}
    return ts, stats, study


def test_a_z_offset_without_disturbances_is_the_missing_moment_feedforward():
    text = _comparison(*_inputs({"external_force": None, "mass_error": 0.0}))[-1]
    assert text.startswith(
        "The simulated payload sits 6.4 cm above its target on average: the attitude loop "
        "has no cable-moment feed-forward"
    )


def test_a_z_offset_with_disturbances_names_them_too():
    """With a drawn external force and mass error, run 0's offset is not the feed-forward's
    alone: the report must not blame it all on the attitude loop."""
    box = [[-0.5, 0.5], [-0.5, 0.5], [-0.3, 0.3]]
    for dist in ({"external_force": box, "mass_error": 0.1}, {"mass_error": 0.1}):
        text = _comparison(*_inputs(dist))[-1]
        assert text.startswith(
            "The simulated payload sits 6.4 cm above its target on average in run 0, and not "
            "only for want of a cable-moment feed-forward: run 0's disturbances (external "
            "force [+0.45, -0.36, +0.27] N, payload mass 0.672 kg while the controller keeps "
            "the nominal) are constant force errors"
        ), text
        assert "remove that part." in text


def test_winches_without_a_length_target_move_by_feedback_as_measured():
    """No segment moves a cable length, yet eq. 31's feedback drives the winches: the
    sentence said no winch could saturate; it gives the run's largest |l̇| and clipping."""
    ts = _inputs({})[0]
    ts["winch_speed"][0, 2, 1] = -0.0123  # m/s, cable 2 at t = 0.04 s
    run = {"run": 4, "winch_saturated_fraction": [0.0, 0.25, 0.1]}
    assert _saturation_story(ts, {}, run) == (
        "No segment of this maneuver moves a cable length (the desired winch speeds are "
        "zero), so the winches move only by the feedback of eq. 31 on the cable-length "
        "errors: in run 4 the largest |l̇| is 12.3 mm/s (cable 2 at 0.04 s), and the speed "
        "limit clipped cable 2 the most, 25.0 % of the time."
    )
    assert _saturation_story(ts, {}, run, winched=False) == (
        "The cables keep their lengths (ACTS: no winches): no winch can saturate."
    )
