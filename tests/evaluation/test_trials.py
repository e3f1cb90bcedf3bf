"""A trial's own failures: an error or an unstable simulation fails that trial with its cause, not the
evaluation."""

from types import SimpleNamespace

import mujoco

from drivers.evaluation.trials import Report, crashed, instability

BALL = """<mujoco><worldbody><body name="ball"><freejoint/><geom size="0.01" mass="0.01"/></body></worldbody></mujoco>"""


def test_an_unstable_simulation_is_named_with_its_body():
    model = mujoco.MjModel.from_xml_string(BALL)
    cell = SimpleNamespace(model=model, data=mujoco.MjData(model))
    mujoco.mj_step(model, cell.data)
    assert instability(cell) is None
    cell.data.qvel[3] = 1e12   # beyond MuJoCo's bound on a velocity: it warns and resets the data
    mujoco.mj_step(model, cell.data)
    cause = instability(cell)
    assert cause is not None and "QVEL at DOF 3, body ball" in cause


def test_a_trial_that_raised_is_a_failure_with_its_error():
    error = 'Traceback (most recent call last):\n  File "x.py", line 3, in f\n    g()\nValueError: no scene 7'
    trial = crashed({"seed": 7}, error)
    assert not trial.success and trial.tree_status == "ERROR"
    assert trial.causes == ['trial raised ValueError: no scene 7 (File "x.py", line 3, in f)']
    report = Report("t", 7, [trial]).as_dict()
    assert report["tsr"] == 0 and report["false_successes"] == 0 and report["failures"][0]["seed"] == 7
