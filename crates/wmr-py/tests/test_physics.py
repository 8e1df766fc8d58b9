"""The closed loop on MuJoCo (wmr.physics): a 5 s run, its truth against
MuJoCo's own state, and the errors of bad input."""

import math
import time

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import wmr
from wmr import physics


def test_a_five_second_closed_loop_is_safe_and_finite(capsys):
    bed = physics.Testbed("paper-line")
    start = time.perf_counter()
    run = bed.run("aukf", seed=0, duration=5.0)
    wall = time.perf_counter() - start
    assert len(run["t"]) == 250
    assert not (run["clearance"] < 0.0).any()
    for k in ("est_x", "est_y", "est_theta", "est_i_l", "est_i_r", "est_delta", "nees"):
        assert np.isfinite(run[k]).all(), k
    # The robot closes on the reference (2.8 m behind it at the start).
    assert run["e"][0] > 2.5 and run["e"][-1] < 0.2 * run["e"][0]
    # The estimate follows the physics' pose (camera noise 2 cm).
    assert np.sqrt(np.mean(run["pose_err"] ** 2)) < 0.05
    ticks = len(run["t"])
    with capsys.disabled():
        print(f"\n5 s MuJoCo closed loop: {wall:.3f} s wall, {1e6 * wall / ticks:.0f} µs per "
              f"control tick (20 physics steps, SlipFilter, Reference, Controller)")


def test_the_library_slip_model_is_the_librarys_default():
    # The fields name the library's defaults (R27), which the paper's
    # scenarios override: Gauss-Markov slip and the guarded AUKF.
    f = physics.LIBRARY_SLIP
    assert f["estimator.slip.dynamics"]["kind"] == "gauss_markov"
    assert f["estimator.adaptive.ratio_max"] == 2.0
    assert f["estimator.adaptive.consistency_window"] == 100
    import json
    paper = json.loads(wmr._native.scenario_json("paper-line"))
    assert paper["estimator"]["slip"]["dynamics"]["kind"] == "random_walk"
    lib = json.loads(wmr._native.scenario_json("paper-line", f))
    assert lib["estimator"]["slip"]["dynamics"] == f["estimator.slip.dynamics"]


def test_the_slip_truth_is_the_hub_kinematics():
    # Rolling straight at 8 rad/s on mu = 1: no slip; a turn: the wheels'
    # hub speeds are r·ω and δ is below 0.01 (the contact's creep).
    bed = physics.Testbed("paper-line")
    d = mujoco.MjData(bed.model)
    bed._start(d)
    for k in range(150):
        d.ctrl[:] = [8.0, 8.0] if k < 100 else [6.0, 10.0]
        mujoco.mj_step(bed.model, d, nstep=20)
        if k == 99:
            i_l, i_r, delta = bed.slip(d)
            assert abs(i_l) < 1e-3 and abs(i_r) < 1e-3 and abs(delta) < 1e-3
    i_l, i_r, delta = bed.slip(d)
    assert abs(i_l) < 1e-3 and abs(i_r) < 1e-3 and 0.0 < delta < 0.01
    # The yaw rate is eq 6's (r/b)(ω_R − ω_L) under that slip.
    w = d.qvel[bed.dadr]
    yaw = bed._twist(d, bed.chassis)[2]
    assert math.isclose(yaw, bed.r * (w[1] - w[0]) / bed.b, rel_tol=0.01)


def test_slip_appears_where_the_grip_runs_out():
    # A 16 rad/s step from rest on a mu = 0.2 floor: the wheels spin up
    # long before the robot does.
    bed = physics.Testbed("paper-line", floor_mu=0.2)
    d = mujoco.MjData(bed.model)
    bed._start(d)
    d.ctrl[:] = [16.0, 16.0]
    mujoco.mj_step(bed.model, d, nstep=300)
    i_l, i_r, _ = bed.slip(d)
    assert i_l > 0.3 and i_r > 0.3


def test_bad_input_is_a_wmr_error(tmp_path):
    with pytest.raises(wmr.WmrError, match="no such file"):
        physics.Testbed(robot=tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body>")
    with pytest.raises(wmr.WmrError, match="does not parse"):
        physics.Testbed(robot=bad)
    text = open(physics.ROBOT).read()
    renamed = tmp_path / "renamed.xml"
    renamed.write_text(text.replace('joint name="left_wheel"', 'joint name="wheel_l"')
                       .replace('joint="left_wheel"', 'joint="wheel_l"'))
    with pytest.raises(wmr.WmrError, match="no joint `left_wheel`"):
        physics.Testbed(robot=renamed)
    physics.Testbed(robot=renamed, wheels=("wheel_l", "right_wheel"))
    with pytest.raises(wmr.WmrError, match=r"obstacles\[0\].*outside the floor"):
        physics.Testbed("paper-line", floor_size=5.0)
    with pytest.raises(wmr.WmrError, match="does not divide"):
        physics.Testbed(timestep=0.003)
    with pytest.raises(wmr.WmrError, match="law"):
        physics.Testbed().run(law="pid")
    with pytest.raises(wmr.WmrError, match="slip_model"):
        physics.Testbed().run(slip_model="magic")
    with pytest.raises(wmr.WmrError, match="drive"):
        physics.Testbed().run(drive={"accel_limit": 10.0})
    with pytest.raises(wmr.WmrError, match="actuator"):
        physics.Testbed().run(drive={"time_constant": -1.0, "accel_limit": 10.0}, duration=0.1)
    # A servo a billion times too stiff for Euler at 1 ms blows up.
    stiff = tmp_path / "stiff.xml"
    stiff.write_text(text.replace('kv="5" forcerange="-10 10"', 'kv="1e9"'))
    with pytest.raises(wmr.WmrError, match="unstable"):
        physics.Testbed(robot=stiff).run(duration=2.0)
