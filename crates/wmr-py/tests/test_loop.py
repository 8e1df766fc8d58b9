"""The closed loop stepped from Python (``Plant`` + ``SlipFilter`` +
``Reference`` + ``Controller``) is the loop ``wmr run`` runs: every logged
quantity agrees with ``run_scenario`` on the same scenario and seed."""

import numpy as np
import pytest

import wmr

STATE = ("est_x", "est_y", "est_theta", "est_i_r", "est_i_l", "est_delta")


def python_loop(scenario, filter, seed, set=None):
    plant = wmr.Plant(scenario, seed=seed, set=set)
    f = wmr.SlipFilter(scenario, filter, channels=("pose",), set=set)
    ref = wmr.Reference(scenario, set=set)
    ctl = wmr.Controller(scenario, set=set)
    rows = {k: [] for k in STATE + ("x", "y", "theta", "ref_x", "ref_y",
                                     "cmd_omega_l", "cmd_omega_r", "omega_l", "omega_r")}
    for _ in range(plant.steps):
        truth = plant.truth
        s = plant.sense()
        est = f.step(s["t"], s["omega_l"], s["omega_r"], pose=s["pose"], velocity=s["velocity"])
        r = ref.at(s["t"], est["x"])
        c = ctl.step(est["x"], r)
        wl, wr = plant.apply(c["omega_l"], c["omega_r"])
        for k, v in zip(STATE, est["x"]):
            rows[k].append(v)
        for k, v in zip(("x", "y", "theta"), truth):
            rows[k].append(v)
        rows["ref_x"].append(r["x"])
        rows["ref_y"].append(r["y"])
        rows["cmd_omega_l"].append(c["omega_l"])
        rows["cmd_omega_r"].append(c["omega_r"])
        rows["omega_l"].append(wl)
        rows["omega_r"].append(wr)
    return {k: np.array(v) for k, v in rows.items()}


#: The camera alone: ``SlipFilter`` fuses a pose and a velocity reading one
#: after the other, as a robot log's columns are, where the closed loop of a
#: ``pose_velocity`` scenario fuses them as one 6-D reading.
POSE = {"sensors.kind": "pose"}
#: And a sampling period whose multiples are exact in binary, so that the
#: filter's step (the row's time difference) is exactly T_s.
EXACT = {**POSE, "ts": 1.0 / 64.0}


@pytest.mark.parametrize("scenario,filter", [("paper-line", "aukf"), ("paper-circle", "ukf"),
                                             ("paper-line", "ukf"), ("paper-circle", "aukf")])
def test_the_python_loop_is_the_run(scenario, filter):
    ours = python_loop(scenario, filter, seed=4, set=EXACT)
    run = wmr.run_scenario(scenario, filter, seed=4, set=EXACT)
    for k, v in ours.items():
        worst = np.abs(v - run[k]).max()
        assert worst < 1e-12, (k, worst)
    # Not trivially equal: the robot moved, the slip estimate moved.
    assert np.ptp(ours["x"]) > 10 and np.ptp(ours["est_i_l"]) > 0.05


def test_at_the_papers_period_the_loop_agrees_to_the_last_bits():
    # T_s = 0.02 s: k·T_s − (k−1)·T_s differs from T_s in the last bit, and
    # the controller's gains carry that into the wheel commands.
    ours = python_loop("paper-line", "aukf", seed=4, set=POSE)
    run = wmr.run_scenario("paper-line", "aukf", seed=4, set=POSE)
    for k, v in ours.items():
        worst = (np.abs(v - run[k]) / np.maximum(1.0, np.abs(run[k]))).max()
        assert worst < 1e-11, (k, worst)


def test_a_different_seed_is_a_different_run():
    a = python_loop("paper-line", "ukf", seed=1, set=POSE)
    run = wmr.run_scenario("paper-line", "ukf", seed=2, set=POSE)
    assert np.abs(a["est_x"] - run["est_x"]).max() > 1e-4


def test_the_parts_refuse_bad_input():
    ctl = wmr.Controller("paper-line")
    ref = wmr.Reference("paper-line")
    r = ref.at(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(wmr.WmrError, match="x"):
        ctl.step([0.0, 0.0], r)
    with pytest.raises(wmr.WmrError, match="reference"):
        ctl.step([0.0, 0.0, 0.0], {"x": 0.0})
    with pytest.raises(wmr.WmrError, match="obstacle 3"):
        ctl.step([0.0, 0.0, 0.0], r, obstacles=[3])
    with pytest.raises(wmr.WmrError, match="t"):
        ref.at(float("nan"), [0.0, 0.0, 0.0])
    with pytest.raises(wmr.WmrError):
        ctl.step([0.0, 0.0, float("nan")], r)
    # The safety filter's variances: six of them, finite.
    with pytest.raises(wmr.WmrError, match="var"):
        ctl.step([0.0, 0.0, 0.0], r, var=[0.0] * 5)
    with pytest.raises(wmr.WmrError, match="safety"):
        ctl.step([0.0, 0.0, 0.0], r, var=[float("nan")] * 6)
    assert ctl.step([0.0, 0.0, 0.0], r, var=[1e-4] * 6)["safety_active"] is False
    plant = wmr.Plant("paper-line")
    plant.sense()
    with pytest.raises(wmr.WmrError, match="step 0"):
        plant.apply(float("inf"), 0.0)
    # The estimate inside an avoidance region: stopped wheels, flagged.
    c = ctl.step([8.0, 10.0, 0.0], r)
    assert c["collision"] and c["omega_l"] == 0.0 == c["omega_r"]
