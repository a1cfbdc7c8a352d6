"""The Python package against the CLI and the problem files it reads."""

import copy
import json
import subprocess
import threading
import time

import numpy as np
import pytest

import sinew
from conftest import ARM26, ARM26_IK, PLANAR_ARM, ROOT, SHOULDER, cli_command, load_json, press_ctrl_c_until_stopped, without_timing

T_END = 0.5


@pytest.fixture(scope="module")
def shoulder_qp():
    return sinew.simulate(str(SHOULDER), resolver="qp", seed=0, t_end=T_END)


def test_summary_equals_the_cli_summary_json(shoulder_qp, cli, tmp_path):
    cli("simulate", SHOULDER, "--resolver", "qp", "--seed", 0, "--t-end", T_END, "--out", tmp_path, "--no-plots")
    from_cli = load_json(tmp_path / "summary.json")
    assert set(shoulder_qp["summary"]) == set(from_cli)
    assert without_timing(shoulder_qp["summary"]) == without_timing(from_cli)


def test_pinv_summary_equals_the_cli_on_the_planar_arm(cli, tmp_path):
    run = sinew.simulate(PLANAR_ARM, resolver="pinv", seed=3, t_end=0.3, dt=0.002)
    cli("simulate", PLANAR_ARM, "--resolver", "pinv", "--seed", 3, "--t-end", 0.3, "--dt", 0.002, "--out", tmp_path, "--no-plots")
    assert without_timing(run["summary"]) == without_timing(load_json(tmp_path / "summary.json"))
    assert run["summary"]["resolver"] == "pinv"


def test_every_resolver_runs_and_equals_the_cli(cli, tmp_path):
    for resolver in sinew.RESOLVERS:
        run = sinew.simulate(PLANAR_ARM, resolver=resolver, t_end=0.1)
        out = tmp_path / resolver
        cli("simulate", PLANAR_ARM, "--resolver", resolver, "--t-end", 0.1, "--out", out, "--no-plots")
        assert without_timing(run["summary"]) == without_timing(load_json(out / "summary.json")), resolver


def test_arrays_have_the_shapes_and_names_of_the_problem(shoulder_qp):
    problem = load_json(SHOULDER)
    coordinates = [j["name"] for j in problem["joints"] if j.get("kind", "revolute") != "fixed"]
    muscles = [m["name"] for m in problem["muscles"]]
    run = shoulder_qp
    assert run["coordinates"] == coordinates
    assert run["muscles"] == muscles
    records = round(T_END / 1e-3) + 1
    n, m = len(coordinates), len(muscles)
    for key in ["q", "qd", "q_ref"]:
        assert run[key].shape == (records, n) and run[key].dtype == np.float64, key
    for key in ["tendon_length", "force", "activation", "u"]:
        assert run[key].shape == (records, m) and run[key].dtype == np.float64, key
    for key in ["t", "V", "Vdot_design", "Vdot_actual", "zeta_rate_error", "residual", "solve_us", "status"]:
        assert run[key].shape == (records,), key
    assert run["t"][0] == 0.0 and run["t"][-1] == pytest.approx(T_END)
    assert set(run["status"]) <= {"solved", "saturated", "failed"}
    # The arrays are the trace the summary was computed from.
    summary = run["summary"]
    assert summary["t_end"] == T_END and summary["seed"] == 0 and summary["resolver"] == "qp"
    assert np.degrees(run["q"][0]) == pytest.approx(summary["initial_q_deg"])
    assert run["V"][0] == summary["lyapunov"]["v0"] and run["V"][-1] == summary["lyapunov"]["v_end"]
    for i, ms in enumerate(summary["muscles"]):
        assert ms["name"] == muscles[i]
        assert run["force"][-1, i] == ms["final_force_n"]
        assert run["activation"][-1, i] == ms["final_activation"]


def test_a_dict_problem_equals_the_file(shoulder_qp):
    problem = load_json(SHOULDER)
    run = sinew.simulate(problem, resolver="qp", seed=0, t_end=T_END)
    assert without_timing(run["summary"]) == without_timing(shoulder_qp["summary"])
    for key in ["t", "q", "qd", "q_ref", "force", "activation", "u", "V"]:
        np.testing.assert_array_equal(run[key], shoulder_qp[key], err_msg=key)


def test_numpy_values_inside_a_dict_problem_are_accepted():
    problem = load_json(PLANAR_ARM)
    problem["gravity"] = np.array(problem["gravity"], dtype=float)
    problem["bodies"][0]["mass"] = np.float64(problem["bodies"][0]["mass"])
    a = sinew.simulate(problem, t_end=0.05)
    b = sinew.simulate(PLANAR_ARM, t_end=0.05)
    np.testing.assert_array_equal(a["q"], b["q"])


def test_negative_mass_raises_value_error_naming_the_field(tmp_path):
    problem = load_json(SHOULDER)
    problem["bodies"][0]["mass"] = -1.0
    with pytest.raises(ValueError, match=r"<dict>: field `bodies\[0\]\.mass`"):
        sinew.simulate(problem)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(problem))
    with pytest.raises(ValueError) as err:
        sinew.simulate(str(path), resolver="qp", seed=0)
    assert "bad.json" in str(err.value) and "bodies[0].mass" in str(err.value)


def test_the_error_message_is_the_clis(tmp_path, cli):
    problem = load_json(PLANAR_ARM)
    problem["muscles"][0]["f_max"] = "strong"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(problem))
    with pytest.raises(ValueError) as err:
        sinew.simulate(path)
    out = subprocess.run(cli_command() + ["validate", str(path)], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode != 0
    assert str(err.value) in out.stderr
    assert "muscles[0].f_max" in str(err.value)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"resolver": "simplex"}, "resolver: unknown resolver `simplex`"),
        ({"seed": -1}, "seed"),
        ({"t_end": -1.0}, "simulation.t_end_s"),
        ({"dt": 0.0}, "simulation.dt_s"),
        ({"motion": "walk.mot"}, "walk.mot"),
        ({"lowpass_hz": 6.0}, "lowpass_hz"),
    ],
)
def test_bad_arguments_raise_value_error(kwargs, needle):
    with pytest.raises(ValueError, match=needle.replace("[", r"\[").replace(".", r"\.")):
        sinew.simulate(SHOULDER, **kwargs)


def test_bad_problem_arguments():
    with pytest.raises(ValueError, match="no_such_problem.json"):
        sinew.simulate("no_such_problem.json")
    with pytest.raises(TypeError, match="problem"):
        sinew.simulate(42)
    problem = load_json(PLANAR_ARM)
    problem["not_a_field"] = 1
    with pytest.raises(ValueError, match="not_a_field"):
        sinew.simulate(problem)


def test_an_infeasible_run_raises_runtime_error():
    problem = load_json(SHOULDER)
    # Muscles at 1 % of their strength cannot hold the initial posture.
    for m in problem["muscles"]:
        m["f_max"] *= 0.01
    with pytest.raises(RuntimeError, match="cannot be held"):
        sinew.simulate(problem, t_end=0.05)


def test_inspect_equals_the_cli(cli):
    q, qd = [0.1, -0.2, 0.3], [0.5, 0.1, -0.4]
    mine = sinew.inspect(SHOULDER, q, qd)
    theirs = json.loads(cli("inspect", SHOULDER, "--q", "0.1,-0.2,0.3", "--qd", "0.5,0.1,-0.4", "--json"))
    for key, value in theirs.items():
        if key == "muscles":
            assert mine[key] == value
        elif isinstance(value, list) and value and isinstance(value[0], str):
            assert mine[key] == value
        else:
            np.testing.assert_array_equal(mine[key], np.asarray(value), err_msg=key)
    assert mine["mass_matrix"].shape == (3, 3)
    assert mine["coordinates"] == ["flexion", "internal_rotation", "adduction"]
    assert mine["moment_arms"].shape == (8, 3)
    np.testing.assert_array_equal(mine["moment_arms"][2], theirs["muscles"][2]["moment_arms"])
    assert sinew.inspect(SHOULDER, np.degrees(q), deg=True)["q"] == pytest.approx(q)
    assert (sinew.inspect(SHOULDER, q)["qd"] == 0).all()


def test_inspect_rejects_wrong_counts_and_nan():
    with pytest.raises(ValueError, match="q: got 2 values, the model has 3 joints"):
        sinew.inspect(SHOULDER, [0.1, 0.2])
    with pytest.raises(ValueError, match="qd: value 2 .* is not a finite number"):
        sinew.inspect(SHOULDER, [0.1, 0.2, 0.3], [0.0, float("nan"), 0.0])


def test_compare_runs_each_resolver_like_the_cli(cli, tmp_path):
    c = sinew.compare(PLANAR_ARM, seed=1, t_end=0.2)
    assert c["problem"] == "planar_arm"
    assert [r["resolver"] for r in c["runs"]] == ["pinv", "qp"]
    assert [r["summary"]["resolver"] for r in c["results"]] == ["pinv", "qp"]
    assert c["results"][1]["activation"].shape == (201, len(c["results"][1]["muscles"]))
    assert "RMS error" in c["table"]
    cli("compare", PLANAR_ARM, "--seed", 1, "--t-end", 0.2, "--out", tmp_path, "--no-plots")
    from_cli = load_json(tmp_path / "compare.json")
    assert without_timing(from_cli) == without_timing({"problem": c["problem"], "runs": c["runs"]})
    with pytest.raises(ValueError, match="resolvers"):
        sinew.compare(PLANAR_ARM, resolvers=[])
    with pytest.raises(ValueError, match="unknown resolver"):
        sinew.compare(PLANAR_ARM, resolvers=["pinv", "lp"])


def test_run_study_from_a_dict_equals_the_cli(cli, tmp_path):
    study = {
        "name": "python-test",
        "base": str(SHOULDER),
        "resolver": "qp",
        "seeds": [0],
        "t_end_s": 0.2,
        "variants": [{"name": "baseline"}, {"name": "protect SUPSP", "weights": {"SUPSP": 10}}],
    }
    result = sinew.run_study(study, jobs=2)
    report = result["report"]
    assert [v["name"] for v in report["variants"]] == ["baseline", "protect SUPSP"]
    assert len(report["runs"]) == 2 and report["complete"]
    assert "protect SUPSP" in result["table"]
    rows = result["rows"]
    assert len(rows) == 2 * 8
    assert rows[0]["variant"] == "baseline" and rows[0]["seed"] == 0 and rows[0]["status"] == "ok"
    assert isinstance(rows[0]["final_activation"], float)
    # The same study from a file, by the CLI: the same study.json.
    path = tmp_path / "study.json"
    path.write_text(json.dumps(study))
    cli("study", path, "--out", tmp_path / "out", "--no-plots", "--jobs", 1)
    from_cli = load_json(tmp_path / "out" / "study.json")
    # The fingerprint hashes the study's source (a file here, a dict there); nothing else differs.
    assert without_timing(from_cli, also={"fingerprint"}) == without_timing(report, also={"fingerprint"})
    bad = copy.deepcopy(study)
    bad["variants"][1]["weights"] = {"NO_SUCH_MUSCLE": 2}
    with pytest.raises(ValueError, match="NO_SUCH_MUSCLE"):
        sinew.run_study(bad)


def test_the_gil_is_released_during_a_run():
    done = threading.Event()
    result = {}

    def work():
        result["run"] = sinew.simulate(SHOULDER, resolver="pinv", t_end=1.0)
        done.set()

    thread = threading.Thread(target=work)
    thread.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
    thread.join()
    assert result["run"]["t"].shape == (1001,)
    # With the GIL held for the whole run this thread could not have counted at all.
    assert ticks > 1000


def test_ctrl_c_stops_a_run():
    # A run of tens of seconds even on a fast idle core, if nothing stopped it: 60 s
    # simulated with the QP on its reference back end, clarabel (tens of µs a solve), under
    # RK4 at 1 ms (240 000 solves; the default adaptive integrator takes long steps once the
    # arm holds its posture).
    problem = json.loads(SHOULDER.read_text())
    problem["resolver"] = {"kind": "qp", "qp": {"backend": "clarabel"}}
    problem["simulation"]["integrator"] = "rk4"
    problem["simulation"]["dt_s"] = 0.001
    press_ctrl_c_until_stopped(lambda: sinew.simulate(problem, t_end=60.0), 15.0)


def test_package_metadata():
    assert {"pinv", "qp"} <= set(sinew.RESOLVERS)
    assert isinstance(sinew.__version__, str)


def read_sto(path):
    """An OpenSim .sto/.mot table: (column names, rows as a float array)."""
    with open(path) as f:
        lines = f.read().splitlines()
    start = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader") + 1
    names = lines[start].split("\t")
    rows = np.array([[float(x) for x in l.split("\t")] for l in lines[start + 1 :] if l.strip()])
    return names, rows


def test_simulate_along_a_motion_equals_the_cli(cli, tmp_path):
    run = sinew.simulate(ARM26, resolver="qp", motion=ARM26_IK, lowpass_hz=6.0, t_end=0.2)
    cli("simulate", ARM26, "--resolver", "qp", "--motion", ARM26_IK, "--lowpass-hz", 6, "--t-end", 0.2, "--out", tmp_path, "--no-plots")
    assert without_timing(run["summary"]) == without_timing(load_json(tmp_path / "summary.json"))
    # The reference is the motion: q_ref at t = 0 is its first frame (degrees in the file).
    names, rows = read_sto(ARM26_IK)
    for j, c in enumerate(run["coordinates"]):
        assert abs(np.degrees(run["q_ref"][0, j]) - rows[0, names.index(c)]) < 0.5, c


def test_static_opt_equals_the_cli_and_balances_the_torque(cli, tmp_path):
    so = sinew.static_opt(ARM26, ARM26_IK, lowpass_hz=6.0)
    cli("static-opt", ARM26, "--motion", ARM26_IK, "--lowpass-hz", 6, "--out", tmp_path, "--no-plots")
    timing = {"mean_us_per_frame"}
    assert without_timing(so["summary"], timing) == without_timing(load_json(tmp_path / "summary.json"), timing)
    names, rows = read_sto(tmp_path / "static_optimization_activation.sto")
    frames, m = so["activation"].shape
    assert so["t"].shape == (frames,) and m == len(so["muscles"]) and rows.shape[0] == frames
    for i, muscle in enumerate(so["muscles"]):
        assert np.allclose(so["activation"][:, i], rows[:, names.index(muscle)], rtol=0, atol=1e-7), muscle
    assert so["torque"].shape == (frames, len(so["coordinates"]))
    assert so["torque_residual"].max() <= 1e-6
    assert so["reserve_torque"] is None
    assert so["activation"].min() >= 0.0 and so["activation"].max() <= 1.0


def test_static_opt_metabolics_equal_the_clis_table(cli, tmp_path):
    so = sinew.static_opt(ARM26, ARM26_IK, lowpass_hz=6.0, metabolics="bhargava2004")
    cli("static-opt", ARM26, "--motion", ARM26_IK, "--lowpass-hz", 6, "--metabolics", "bhargava2004",
        "--out", tmp_path, "--no-plots")
    names, rows = read_sto(tmp_path / "metabolics.sto")
    frames, m = so["activation"].shape
    assert so["metabolics"].shape == (frames, m + 1)
    for i, column in enumerate(so["muscles"] + ["total"]):
        assert np.allclose(so["metabolics"][:, i], rows[:, names.index(column)], rtol=1e-12, atol=0), column
    e = so["summary"]["metabolics"]
    assert e["model"] == "bhargava2004"
    # The total is the muscles plus basal, and basal is positive.
    assert np.allclose(so["metabolics"][:, -1], so["metabolics"][:, :-1].sum(axis=1) + e["basal_w"], rtol=1e-12)
    assert e["basal_w"] > 0
    assert sinew.static_opt(ARM26, ARM26_IK, lowpass_hz=6.0, metabolics="none")["metabolics"] is None
    with pytest.raises(ValueError, match="metabolics"):
        sinew.static_opt(ARM26, ARM26_IK, metabolics="margaria1968")


def test_static_opt_with_reserves_and_bad_arguments():
    so = sinew.static_opt(ARM26, ARM26_IK, reserves=1.0, reserve_weight=10.0)
    assert so["reserve_torque"].shape == so["torque"].shape
    with pytest.raises(ValueError, match="reserves"):
        sinew.static_opt(ARM26, ARM26_IK, reserves=-1.0)
    with pytest.raises(ValueError, match="reserve_weight"):
        sinew.static_opt(ARM26, ARM26_IK, reserve_weight=2.0)
    with pytest.raises(ValueError, match="no_such.mot"):
        sinew.static_opt(ARM26, "no_such.mot")
    with pytest.raises(TypeError, match="motion"):
        sinew.static_opt(ARM26, 3)


def test_compare_along_a_motion_equals_the_cli_with_its_static_opt_row(cli, tmp_path):
    c = sinew.compare(ARM26, resolvers=["qp"], motion=ARM26_IK, lowpass_hz=6.0, t_end=0.2)
    cli("compare", ARM26, "--resolvers", "qp", "--motion", ARM26_IK, "--lowpass-hz", 6, "--t-end", 0.2, "--out", tmp_path, "--no-plots")
    from_cli = load_json(tmp_path / "compare.json")
    assert without_timing(c["runs"]) == without_timing(from_cli["runs"])
    timing = {"mean_us_per_frame"}
    assert without_timing(c["activation_rows"], timing) == without_timing(from_cli["activation_rows"], timing)
    assert [r["label"] for r in c["activation_rows"]] == ["static_opt"]
    assert "static_opt" in c["table"]
    with pytest.raises(ValueError, match="reference"):
        sinew.compare(ARM26, resolvers=["qp"], t_end=0.1, reference_sto=ARM26_IK)


def test_a_run_too_long_to_keep_in_memory_raises_memory_error():
    """10⁷ records of a 300-muscle shoulder need hundreds of GB: refused before it starts."""
    p = load_json(SHOULDER)
    base = p["muscles"]
    grown = []
    for j in range(300):
        mu = copy.deepcopy(base[j % len(base)])
        mu["name"] = f"{mu['name']}_{j // len(base)}"
        mu["f_max"] = mu["f_max"] * len(base) / 300
        grown.append(mu)
    p["muscles"] = grown
    start = time.monotonic()
    with pytest.raises(MemoryError, match="records need about"):
        sinew.simulate(p, t_end=1e4)
    assert time.monotonic() - start < 60


G10 = ROOT / "tests" / "data" / "opensim" / "gait10dof18musc"
WALK = dict(lowpass_hz=6.0, external_loads=G10 / "subject01_walk_grf.xml", t_start=0.5, t_end=1.9)


def test_inverse_dynamics_with_ground_reactions_equals_the_cli(cli, tmp_path):
    r = sinew.inverse_dynamics(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", **WALK)
    cli("inverse-dynamics", G10 / "subject01.osim", "--motion", G10 / "subject01_walk_IK.mot", "--lowpass-hz", 6,
        "--t-start", 0.5, "--t-end", 1.9, "--external-loads", G10 / "subject01_walk_grf.xml", "--out", tmp_path,
        "--no-plots")
    names, rows = read_sto(tmp_path / "inverse_dynamics.sto")
    assert names[1:] == r["columns"] and names[1:4] == ["pelvis_tilt_moment", "pelvis_tx_force", "pelvis_ty_force"]
    assert r["generalized_force"].shape == rows[:, 1:].shape == (85, 10)
    assert np.allclose(r["t"], rows[:, 0], rtol=0, atol=1e-15)
    assert np.allclose(r["generalized_force"], rows[:, 1:], rtol=1e-12, atol=1e-12)
    timing = {"mean_us_per_frame"}
    assert without_timing(r["summary"], timing) == without_timing(load_json(tmp_path / "summary.json"), timing)
    assert r["summary"]["floating_base"]["body"] == "pelvis"


def test_static_opt_balances_the_ground_reactions():
    bare = sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", lowpass_hz=6.0, t_start=0.5, t_end=1.9)
    loaded = sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", **WALK)
    ty = bare["coordinates"].index("pelvis_ty")
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)))  # noqa: E731
    # Without the ground the pelvis carries the body weight (728 N RMS); with it the residual (20 N).
    assert rms(bare["torque"][:, ty]) > 700 and rms(loaded["torque"][:, ty]) < 25
    with pytest.raises(TypeError, match="external_loads"):
        sinew.static_opt(ARM26, ARM26_IK, external_loads=3)


def test_simulate_and_compare_take_actuator_files_as_the_cli(cli, tmp_path):
    xml = tmp_path / "flexion_reserve.xml"
    xml.write_text('<OpenSimDocument Version="40000"><ForceSet name="r"><objects><CoordinateActuator name="help">'
                   "<coordinate>flexion</coordinate><optimal_force>2</optimal_force></CoordinateActuator>"
                   "</objects></ForceSet></OpenSimDocument>")
    run = sinew.simulate(SHOULDER, t_end=0.2, actuators=[xml])
    cli("simulate", SHOULDER, "--t-end", 0.2, "--actuators", xml, "--out", tmp_path / "sim", "--no-plots")
    assert [a["name"] for a in run["summary"]["actuators"]["actuators"]] == ["help"]
    assert without_timing(run["summary"]) == without_timing(load_json(tmp_path / "sim" / "summary.json"))
    c = sinew.compare(SHOULDER, resolvers=["pinv", "qp"], t_end=0.2, actuators=[xml])
    assert all(r["actuators"]["actuators"][0]["name"] == "help" for r in c["runs"])
    with pytest.raises(ValueError, match="no_such.xml"):
        sinew.simulate(SHOULDER, t_end=0.2, actuators=["no_such.xml"])


def test_static_opt_with_an_opensim_actuator_file_equals_the_cli(cli, tmp_path):
    strong = G10 / "gait10dof18musc_Strong_actuators.xml"
    so = sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", actuators=[strong], **WALK)
    cli("static-opt", G10 / "subject01.osim", "--motion", G10 / "subject01_walk_IK.mot", "--lowpass-hz", 6,
        "--t-start", 0.5, "--t-end", 1.9, "--external-loads", G10 / "subject01_walk_grf.xml", "--actuators", strong,
        "--out", tmp_path, "--no-plots")
    assert so["actuators"][:3] == ["FX", "FY", "MZ"] and len(so["actuators"]) == 10
    assert so["actuator_force"].shape == (85, 10) and not so["summary"]["failures"]
    assert so["torque_residual"].max() < 1e-9
    names, rows = read_sto(tmp_path / "static_optimization_activation.sto")
    for i, name in enumerate(so["actuators"]):
        assert np.allclose(so["actuator_control"][:, i], rows[:, names.index(name)], rtol=0, atol=1e-9), name
    timing = {"mean_us_per_frame"}
    assert without_timing(so["summary"], timing) == without_timing(load_json(tmp_path / "summary.json"), timing)
    with pytest.raises(ValueError, match="no_such.xml"):
        sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", actuators=["no_such.xml"], **WALK)
def test_static_opt_joint_reactions_and_opensims_options_equal_the_cli(cli, tmp_path):
    # sinew.static_opt(joint_reactions=, step_interval=, activation_exponent=) is the CLI's
    # static-opt --joint-reactions --step-interval --activation-exponent: the same frames,
    # activations, joint_reaction.sto and summary.
    strong = G10 / "gait10dof18musc_Strong_actuators.xml"
    spec = "knee_r,hip_r:parent:femur_r"
    so = sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", actuators=[strong],
                          joint_reactions=spec, step_interval=4, activation_exponent=3.0, **WALK)
    cli("static-opt", G10 / "subject01.osim", "--motion", G10 / "subject01_walk_IK.mot", "--lowpass-hz", 6,
        "--t-start", 0.5, "--t-end", 1.9, "--external-loads", G10 / "subject01_walk_grf.xml", "--actuators", strong,
        "--joint-reactions", spec, "--step-interval", 4, "--activation-exponent", 3, "--out", tmp_path, "--no-plots")
    names, rows = read_sto(tmp_path / "joint_reaction.sto")
    names, rows = names[1:], rows[:, 1:]  # without the time column
    assert np.allclose(read_sto(tmp_path / "joint_reaction.sto")[1][:, 0], so["t"], rtol=0, atol=1e-9)
    assert so["joint_reaction_labels"] == names and so["joint_reactions"].shape == rows.shape == (22, 18)
    assert np.allclose(so["joint_reactions"], rows, rtol=1e-9, atol=1e-6)
    assert names[0] == "knee_r_on_tibia_r_in_ground_fx" and names[9] == "hip_r_on_pelvis_in_femur_r_fx"
    timing = {"mean_us_per_frame"}
    assert without_timing(so["summary"], timing) == without_timing(load_json(tmp_path / "summary.json"), timing)
    plain = sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", actuators=[strong], **WALK)
    assert plain["joint_reactions"] is None and plain["joint_reaction_labels"] is None
    with pytest.raises(ValueError, match="joint_reactions"):
        sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", actuators=[strong],
                         joint_reactions="no_joint", **WALK)
    with pytest.raises(ValueError, match="activation_exponent"):
        sinew.static_opt(G10 / "subject01.osim", G10 / "subject01_walk_IK.mot", activation_exponent=1.0, **WALK)


ARM26_OSIM = ROOT / "tests" / "data" / "opensim" / "arm26.osim"


def test_every_entry_point_takes_an_osim_as_the_cli_does(tmp_path):
    # problems/arm26.json is `sinew import` of arm26.osim: every entry point that takes a problem
    # gives the same result for the model itself (it used to raise the JSON parser's
    # "field `.`: expected value at line 1 column 1").
    so_osim = sinew.static_opt(str(ARM26_OSIM), ARM26_IK, lowpass_hz=6.0)
    so_json = sinew.static_opt(ARM26, ARM26_IK, lowpass_hz=6.0)
    assert np.array_equal(so_osim["activation"], so_json["activation"])
    run_osim = sinew.simulate(ARM26_OSIM, resolver="qp", motion=ARM26_IK, lowpass_hz=6.0, t_end=0.1)
    # Along a motion a model without a problem file gets the closed loop's tracking gains,
    # tolerances and guard band (listed in the summary); the problem file with those is the same run.
    chosen = {c["setting"]: c["value"] for c in run_osim["summary"]["closed_loop"]["choices"]}
    problem = load_json(ARM26)
    lam = problem["controller"]["lambda"]
    problem["controller"].update(kp=chosen["controller.kp"], kd=chosen["controller.kd"],
                                 gamma=chosen["controller.gamma / controller.lambda"] * lam)
    problem["simulation"]["adaptive"].update(rtol=chosen["simulation.adaptive.rtol"], atol=chosen["simulation.adaptive.atol"],
                                             atol_velocity=chosen["simulation.adaptive.atol_velocity"])
    problem["resolver"]["limits"]["window_margin"] = chosen["resolver.limits.window_margin"]
    run_json = sinew.simulate(problem, resolver="qp", motion=ARM26_IK, lowpass_hz=6.0, t_end=0.1)
    assert np.array_equal(run_osim["activation"], run_json["activation"])
    c = sinew.compare(str(ARM26_OSIM), resolvers=["qp"], motion=ARM26_IK, lowpass_hz=6.0, t_end=0.1)
    assert [r["summary"]["resolver"] for r in c["results"]] == ["qp"]
    mine = sinew.inspect(ARM26_OSIM, [0.3, 0.2])
    assert mine["coordinates"] == ["r_shoulder_elev", "r_elbow_flex"]
    assert np.array_equal(mine["mass_matrix"], sinew.inspect(ARM26, [0.3, 0.2])["mass_matrix"])
    study = {"name": "osim-study", "base": str(ARM26_OSIM), "resolver": "qp", "seeds": [0], "t_end_s": 0.05,
             "variants": [{"name": "baseline"}]}
    assert sinew.run_study(study, jobs=1)["report"]["complete"]


def test_simulate_tracks_a_walk_as_the_cli(cli, tmp_path):
    # CMC's job (issue 35): gait10dof18musc along its RRA kinematics with the ground reactions
    # and the pipeline's reserves; the closed loop's choices are made and listed as the CLI's.
    walk = dict(motion=G10 / "subject_adjusted_Kinematics_q.sto", external_loads=G10 / "subject01_walk_grf.xml",
                actuators=[G10 / "gait10dof_Reserve_Actuators.xml"], t_start=0.6, t_end=1.2)
    run = sinew.simulate(G10 / "subject01.osim", resolver="qp", metabolics="none", **walk)
    cli("simulate", G10 / "subject01.osim", "--resolver", "qp", "--metabolics", "none", "--motion", walk["motion"],
        "--external-loads", walk["external_loads"], "--actuators", walk["actuators"][0], "--t-start", 0.6,
        "--t-end", 1.2, "--out", tmp_path, "--no-plots")
    s = run["summary"]
    assert without_timing(s) == without_timing(load_json(tmp_path / "summary.json"))
    chosen = {c["setting"]: c["value"] for c in s["closed_loop"]["choices"]}
    assert chosen["reference.lowpass_hz"] == 6.0 and chosen["external_loads_lowpass_hz"] == 6.0
    assert max(s["tracking"]["rms_error_per_coordinate"]) < 0.05
    assert run["activation"].min() >= 0.0 and run["activation"].max() <= 1.0 + 1e-9


def test_compare_along_a_motion_prepares_the_closed_loop_as_the_cli(cli, tmp_path):
    c = sinew.compare(ARM26_OSIM, resolvers=["qp"], motion=ARM26_IK, t_end=0.2)
    cli("compare", ARM26_OSIM, "--resolvers", "qp", "--motion", ARM26_IK, "--t-end", 0.2, "--out", tmp_path, "--no-plots")
    assert without_timing(c["runs"]) == without_timing(load_json(tmp_path / "compare.json")["runs"])
    chosen = {x["setting"] for x in c["runs"][0]["closed_loop"]["choices"]}
    assert {"reference.lowpass_hz", "controller.kp"} <= chosen
