"""The Python API against independent computations and the Rust CLI's
formats: scenario runs, Monte Carlo, the step and batch filter, robot-log
estimation and tuning, and the errors."""

import math
import tomllib

import numpy as np
import pytest

import wmr
from conftest import SETTINGS, simulated_log


def test_builtin_scenarios_are_listed_with_their_toml():
    names = wmr.scenarios()
    assert {"paper-line", "paper-circle", "exp-line", "exp-circle"} <= set(names)
    text = wmr.scenario_toml("paper-line")
    assert tomllib.loads(text)["robot"]["r"] == 0.125
    # TOML text is a scenario too.
    a = wmr.run_scenario(text, "ukf", seed=3)
    b = wmr.run_scenario("paper-line", "ukf", seed=3)
    assert np.array_equal(a["est_x"], b["est_x"])


def test_a_run_has_one_row_per_step_and_its_distance_is_the_obstacles():
    sc = tomllib.loads(wmr.scenario_toml("paper-line"))
    run = wmr.run_scenario("paper-line", "aukf", seed=0)
    steps = round(sc["duration"] / sc["ts"])
    assert all(len(c) == steps for c in run.values())
    assert run["saturated"].dtype == np.bool_
    # d_ro recomputed from the obstacle's ellipse (eq 21) and the true pose.
    ob = sc["obstacles"][0]
    ac, bc = ob.get("alpha_c", 1.0), ob.get("beta_c", 1.0)
    d = np.sqrt(((run["x"] - ob["x"]) / ac) ** 2 + ((run["y"] - ob["y"]) / bc) ** 2)
    assert np.abs(d - run["d_ro"]).max() < 1e-9
    # e1, e2: the tracking error in the world frame (eq 25's E).
    assert np.abs(run["e1"] - (run["x"] - run["ref_x"])).max() < 1e-12


def test_monte_carlo_metrics_are_those_of_the_single_runs():
    mc = wmr.monte_carlo("paper-line", "ukf", runs=3, first_seed=5)
    assert list(mc["seed"]) == [5, 6, 7]
    for k, seed in enumerate(mc["seed"]):
        run = wmr.run_scenario("paper-line", "ukf", seed=int(seed))
        err = run["est_i_l"] - run["i_l"]
        assert math.isclose(mc["i_l.vs_truth.rmse"][k], np.sqrt(np.mean(err ** 2)), rel_tol=1e-12)
        assert math.isclose(mc["final_position_error"][k],
                            math.hypot(run["e1"][-1], run["e2"][-1]), rel_tol=1e-12)


def test_set_changes_fields_by_dotted_path_and_bad_paths_are_errors():
    a = wmr.run_scenario("paper-line", "ukf", seed=0, set={"controller.k1": 0.5})
    b = wmr.run_scenario("paper-line", "ukf", seed=0)
    assert not np.array_equal(a["x"], b["x"])
    with pytest.raises(wmr.WmrError, match="controller.k9"):
        wmr.run_scenario("paper-line", "ukf", set={"controller.k9": 1.0})


def test_step_by_step_equals_the_batch(log):
    data, _, _ = log
    pose = np.column_stack([data["x"], data["y"], data["theta"]])
    batch = wmr.SlipFilter("paper-line", "aukf", set=SETTINGS).batch(
        data["t"], data["omega_l"], data["omega_r"], pose=pose)
    f = wmr.SlipFilter("paper-line", "aukf", set=SETTINGS)
    for k in range(len(data["t"])):
        z = None if np.isnan(pose[k]).any() else list(pose[k])
        out = f.step(data["t"][k], data["omega_l"][k], data["omega_r"][k], pose=z)
        assert np.array_equal(out["x"], batch["x"][k])
        assert np.array_equal(out["P"], batch["P"][k])
    assert np.array_equal(f.x, batch["x"][-1])


def test_the_filter_tracks_the_simulated_slip(log):
    data, truth, _ = log
    pose = np.column_stack([data["x"], data["y"], data["theta"]])
    out = wmr.SlipFilter("paper-line", "aukf", set=SETTINGS).batch(
        data["t"], data["omega_l"], data["omega_r"], pose=pose)
    tail = slice(300, None)
    pos = np.hypot(*(out["x"][tail, :2] - truth[tail, :2]).T)
    assert pos.mean() < 0.03  # the camera's noise is 0.03 m per axis
    # i_R, i_L, δ within 0.05 of the truth (0.05, 0.1, 0.02) at the end.
    assert np.abs(out["x"][-1, 3:] - truth[-1, 3:]).max() < 0.05


def test_estimate_from_columns_equals_estimate_from_the_csv(log, tmp_path):
    data, _, _ = log
    path = tmp_path / "log.csv"
    cols = list(data)
    with open(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        for k in range(len(data["t"])):
            fh.write(",".join("" if np.isnan(data[c][k]) else repr(float(data[c][k]))
                              for c in cols) + "\n")
    a = wmr.estimate(data, "paper-line", set=SETTINGS)
    b = wmr.estimate(str(path), "paper-line", set=SETTINGS)
    for c in a:
        if isinstance(a[c], np.ndarray):
            assert np.array_equal(a[c], b[c]), c
    assert a["channels"] == ["pose"]
    # The filtered columns are the batch filter's state.
    pose = np.column_stack([data["x"], data["y"], data["theta"]])
    batch = wmr.SlipFilter("paper-line", "ukf", set=SETTINGS).batch(
        data["t"], data["omega_l"], data["omega_r"], pose=pose)
    assert np.abs(a["filtered_x"] - batch["x"][:, 0]).max() < 1e-12
    # The smoother's σ is at most the filter's (it uses the future too).
    assert (a["smoothed_sd_i_l"] <= a["filtered_sd_i_l"] + 1e-15).all()


def test_tune_raises_the_likelihood_and_gives_a_scenario_fragment(log):
    data, _, std = log
    fit = wmr.tune(data, "paper-line", max_iterations=300, set=SETTINGS)
    assert fit["after"] >= fit["before"]
    assert fit["evaluations"] > 10
    assert set(fit["r_std"]) == {"pose"}
    assert np.all(np.abs(np.log(fit["r_std"]["pose"] / std)) < np.log(1.5))
    frag = tomllib.loads(fit["toml"])
    assert len(frag["estimator"]["q"]) == 6


@pytest.mark.parametrize("bad, match", [
    (lambda: wmr.run_scenario("no-such-scenario"), "no-such-scenario"),
    (lambda: wmr.scenario_toml("no-such-scenario"), "built in: paper-line"),
    (lambda: wmr.run_scenario(filter="kalman"), "kalman"),
    (lambda: wmr.SlipFilter(channels=["gps"]), "gps"),
    (lambda: wmr.SlipFilter(channels=["heading"]), "three-quantity"),
    (lambda: wmr.monte_carlo(runs=10 ** 9), "limit"),
])
def test_bad_input_is_a_typed_error(bad, match):
    with pytest.raises(wmr.WmrError, match=match):
        bad()


def test_bad_rows_are_errors_that_name_the_row(log):
    data, _, _ = log
    f = wmr.SlipFilter("paper-line", "ukf", set=SETTINGS)
    f.step(0.0, 8.0, 8.0)
    with pytest.raises(wmr.WmrError, match="row 1"):
        f.step(0.0, 8.0, 8.0)
    with pytest.raises(wmr.WmrError, match="3 values"):
        f.step(1.0, 8.0, 8.0, pose=[0.0, 0.0])
    bad = dict(data)
    bad["x"] = data["x"].copy()
    bad["x"][5] = np.nan  # y and theta still given
    with pytest.raises(wmr.WmrError, match="row 5"):
        wmr.estimate(bad, "paper-line", set=SETTINGS)
    # The batch applies the same NaN rules as a log.
    part = np.column_stack([bad["x"], data["y"], data["theta"]])
    with pytest.raises(wmr.WmrError, match="row 5"):
        wmr.SlipFilter("paper-line", "ukf", set=SETTINGS).batch(
            data["t"], data["omega_l"], data["omega_r"], pose=part)
    with pytest.raises(wmr.WmrError, match="shape"):
        wmr.SlipFilter().batch(data["t"], data["omega_l"], data["omega_r"],
                               pose=np.zeros((3, 3)))
    with pytest.raises(wmr.WmrError, match="unknown columns"):
        wmr.estimate(dict(data, gps=data["t"]), "paper-line")


def test_a_filter_failure_leaves_the_filter_as_it_was():
    f = wmr.SlipFilter("paper-line", "ukf")
    g = wmr.SlipFilter("paper-line", "ukf")
    for h in (f, g):
        h.step(0.0, 8.0, 8.0, pose=[-2.0, -2.0, 0.78])
    with pytest.raises(wmr.WmrError, match="row 1"):
        f.step(0.05, float("nan"), 8.0, pose=[-2.0, -2.0, 0.78])
    # f continues exactly as g, which never saw the failing row.
    a = f.step(0.1, 8.0, 8.0, pose=[-1.95, -1.95, 0.78])
    b = g.step(0.1, 8.0, 8.0, pose=[-1.95, -1.95, 0.78])
    assert np.array_equal(a["x"], b["x"]) and np.array_equal(a["P"], b["P"])


def test_pandas_takes_the_columns_and_gives_a_log_back(log):
    pd = pytest.importorskip("pandas")
    run = pd.DataFrame(wmr.run_scenario("paper-line", "ukf", seed=0))
    assert len(run) == 1000 and "est_i_l" in run
    mc = pd.DataFrame(wmr.monte_carlo("paper-line", "ukf", runs=2))
    assert list(mc["seed"]) == [0, 1]
    data, _, _ = log
    frame = pd.DataFrame(data)
    a = wmr.estimate(frame, "paper-line", set=SETTINGS)
    b = wmr.estimate(data, "paper-line", set=SETTINGS)
    assert np.array_equal(a["smoothed_i_l"], b["smoothed_i_l"])


def test_body_velocity_input_is_the_wheel_speeds_through_the_robot(log):
    # v, omega computed here from the wheel speeds (eq 6 without slip) must
    # give the filter exactly the estimate the wheel speeds give.
    data, _, _ = log
    r, b = 0.125, 0.5
    body = {k: v for k, v in data.items() if k not in ("omega_l", "omega_r")}
    body["v"] = 0.5 * r * (data["omega_l"] + data["omega_r"])
    body["omega"] = r * (data["omega_r"] - data["omega_l"]) / b
    a = wmr.estimate(data, "paper-line", set=SETTINGS)
    c = wmr.estimate(body, "paper-line", set=SETTINGS)
    assert np.abs(a["filtered_x"] - c["filtered_x"]).max() < 1e-9
    assert np.abs(a["smoothed_i_l"] - c["smoothed_i_l"]).max() < 1e-9
    with pytest.raises(wmr.WmrError, match="not both"):
        wmr.estimate({**data, "v": body["v"], "omega": body["omega"]}, "paper-line", set=SETTINGS)


def test_evaluate_scores_the_held_out_pose_against_the_numpy_truth(log):
    # The log is simulated in numpy (conftest), with a slip the filter must
    # learn: through 2 s without the camera, estimating it pays.
    data, truth, _ = log
    cols = {"t": data["t"], "x": truth[:, 0], "y": truth[:, 1], "theta": truth[:, 2]}
    e = wmr.evaluate(data, cols, "paper-line", holdouts=[2.0], every=5.0, offset=3.0,
                     tune=False, set=SETTINGS)
    rows = {f: i for i, f in enumerate(e["filter"])}
    assert set(rows) >= {"slip-blind", "ukf", "aukf"}
    ukf, blind = rows["ukf"], rows["slip-blind"]
    assert e["windows"][ukf] == 3
    assert e["mean"][ukf] < 0.5 * e["mean"][blind]
    # The mean, end and max are the held-out errors' statistics.
    assert e["mean"][ukf] <= e["max"][ukf] and e["end"][ukf] <= e["max"][ukf]
    with pytest.raises(wmr.WmrError, match="holdouts"):
        wmr.evaluate(data, cols, holdouts=[0.0], set=SETTINGS)


def test_the_step_filter_takes_body_velocities_too(log):
    data, _, _ = log
    r, b = 0.125, 0.5
    v = 0.5 * r * (data["omega_l"] + data["omega_r"])
    om = r * (data["omega_r"] - data["omega_l"]) / b
    pose = np.column_stack([data["x"], data["y"], data["theta"]])
    a = wmr.SlipFilter("paper-line", "ukf", set=SETTINGS).batch(
        data["t"], data["omega_l"], data["omega_r"], pose=pose)
    c = wmr.SlipFilter("paper-line", "ukf", set=SETTINGS, input="body").batch(
        data["t"], v, om, pose=pose)
    assert np.abs(a["x"] - c["x"]).max() < 1e-9
    with pytest.raises(wmr.WmrError, match="body"):
        wmr.SlipFilter(input="twist")
