"""The command line end to end: optimize writes its run record, show reads it, design.yaml loops back."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

import comorph
from comorph.record.run_directory import default_run_directory, safe_run_name
from pinocchio_reference import assert_physical


def comorph_cli(*args, cwd=None):
    run = subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert run.returncode == 0, run.stderr
    return run.stdout


@pytest.fixture(scope="module")
def force_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "force"
    comorph_cli("optimize", "--iterations", 5, "--out", out)  # no SPEC: the bundled manipulator
    return out


def test_optimize_writes_history_result_and_design(force_run):
    history = [json.loads(line) for line in (force_run / "history.jsonl").read_text().splitlines()]
    result = json.loads((force_run / "result.json").read_text())
    assert len(history) == result["iterations"] == 5
    assert [h["iteration"] for h in history] == [1, 2, 3, 4, 5]
    for key in ("peak_actuator_force", "constraint_error", "design", "status", "fraction"):
        assert key in history[0]
    assert result["status"] == "finished"
    assert (force_run / "report.html").stat().st_size > 10_000  # a run writes its report by default
    assert result["final"]["peak_actuator_force"] < result["initial"]["peak_actuator_force"]
    assert result["final"]["constraint_error"] <= 1e-6
    assert result["design"] == result["final"]["design"] == history[-1]["design"]
    assert history[-1]["peak_actuator_force"] == pytest.approx(result["final"]["peak_actuator_force"])


def test_result_json_is_consistent_with_its_own_motion(force_run):
    """Re-evaluate the recorded final point from the spec: E and the peak must match, and, from the
    spec alone with the Pinocchio twin, the motion is valid and its peak is that of the forces its
    dynamics need (the arm has one actuator per joint)."""
    result = json.loads((force_run / "result.json").read_text())
    problem = comorph.problem_from_spec(comorph.load_spec(force_run / "spec.yaml"))
    x = np.array(result["x_final"])
    assert problem.constraint_error(x) <= 1e-6 and problem.inequality_violation(x) <= 1e-9
    assert problem.peak_actuator_force(x) == pytest.approx(result["final"]["peak_actuator_force"], rel=1e-12)
    reference = assert_physical(problem, x)
    assert reference.required_peak(problem, x) == pytest.approx(result["final"]["peak_actuator_force"], rel=1e-7)
    # The record's per-frame forces are those at the frame nodes (every node, in the frame transcription).
    assert np.allclose(problem.layout.tau(x)[problem.transcription.node_of_frame], result["final"]["tau"])


def test_design_yaml_is_a_spec_that_optimize_accepts(force_run, tmp_path):
    design = comorph.load_spec(force_run / "design.yaml")
    result = json.loads((force_run / "result.json").read_text())
    assert {n: p.value for n, p in design.parameters.items()} == pytest.approx(result["design"], abs=1e-12)
    comorph_cli("optimize", force_run / "design.yaml", "--iterations", 1, "--no-report", "--out", tmp_path / "again")
    again = json.loads((tmp_path / "again" / "result.json").read_text())
    assert again["initial"]["design"] == pytest.approx(result["design"], abs=1e-12)
    # IK seeded with the optimised first pose starts there and stays on the same branch; the
    # redundant arm's later frames may differ (IK takes the pose nearest the previous frame).
    assert np.allclose(again["initial"]["q"][0], result["final"]["q"][0], atol=1e-6)
    assert np.abs(np.array(again["initial"]["q"]) - result["final"]["q"]).max() < 0.1


def test_from_run_continues_with_a_parameter_edit(force_run, tmp_path):
    out = tmp_path / "edit"
    comorph_cli("optimize", "--from-run", force_run, "--mode", "param", "--param", "link1_length", "--delta", 0.001, "--iterations", 3, "--no-report", "--out", out)
    start = json.loads((force_run / "result.json").read_text())["design"]["link1_length"]
    edited = json.loads((out / "result.json").read_text())
    assert edited["design"]["link1_length"] == pytest.approx(start + 0.003, abs=1e-12)


def test_show_prints_the_table_2_comparison(force_run):
    text = comorph_cli("show", force_run)
    assert "initial" in text and "design optimised" in text and "peak actuator" in text
    result = json.loads((force_run / "result.json").read_text())
    assert f"{result['final']['peak_actuator_force']:.4g}" in text


def test_param_mode_without_a_parameter_is_a_one_line_error(tmp_path):
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--mode", "param", "--out", str(tmp_path)], capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().startswith("error: --mode param needs --param NAME")


def test_a_continued_run_never_overwrites_the_run_it_continues(force_run):
    before = (force_run / "history.jsonl").read_text()
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--from-run", str(force_run), "--out", str(force_run), "--iterations", "1"], capture_output=True, text=True)
    assert run.returncode == 2 and "is the run this one continues" in run.stderr and "Traceback" not in run.stderr
    assert (force_run / "history.jsonl").read_text() == before


def test_the_default_run_directory_never_replaces_an_earlier_run(tmp_path):
    for _ in range(2):
        comorph_cli("optimize", "--iterations", 1, "--no-report", cwd=tmp_path)
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["manipulator_linear-force", "manipulator_linear-force-2"]


def test_show_refuses_a_directory_that_is_not_a_run_in_one_line(tmp_path):
    (tmp_path / "result.json").write_text("[1, 2]")
    run = subprocess.run([sys.executable, "-m", "comorph", "show", str(tmp_path)], capture_output=True, text=True)
    assert run.returncode == 2 and "is not a comorph run record" in run.stderr and "Traceback" not in run.stderr


def test_an_existing_out_is_refused_unless_overwrite_which_clears_it(tmp_path):
    out = tmp_path / "run"
    comorph_cli("optimize", "--iterations", 2, "--no-report", "--no-verify", "--out", out)
    (out / "figures").mkdir()
    (out / "figures" / "old.png").write_bytes(b"old")
    (out / "report.html").write_text("old report")
    before = (out / "history.jsonl").read_text()
    refused = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--iterations", "1", "--no-report", "--no-verify", "--out", str(out)], capture_output=True, text=True)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr and len(refused.stderr.strip().splitlines()) == 1
    assert "already holds a run; give --overwrite to replace it, --resume" in refused.stderr
    assert (out / "history.jsonl").read_text() == before and (out / "report.html").exists()
    comorph_cli("optimize", "--iterations", 1, "--no-report", "--no-verify", "--out", out, "--overwrite")
    assert len((out / "history.jsonl").read_text().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["design.yaml", "history.jsonl", "result.json", "spec.yaml"]  # the old report and figures went


def test_overwrite_never_deletes_a_directory_that_holds_no_run(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    refused = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--iterations", "1", "--out", str(tmp_path), "--overwrite"], capture_output=True, text=True)
    assert refused.returncode == 2 and "holds other files and no run" in refused.stderr and "Traceback" not in refused.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_spec_name_never_takes_the_run_directory_out_of_runs(tmp_path):
    data = yaml.safe_load(comorph.examples.bundled_spec("manipulator_linear").read_text())
    data["name"] = "../../escaped"
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "spec.yaml").write_text(yaml.safe_dump(data))
    comorph_cli("optimize", "spec.yaml", "--iterations", 1, "--no-report", "--no-verify", cwd=tmp_path / "work")
    assert sorted(p.name for p in (tmp_path / "work" / "runs").iterdir()) == ["escaped-force"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"] and sorted(p.name for p in (tmp_path / "work").iterdir()) == ["runs", "spec.yaml"]


@pytest.mark.parametrize(
    ("name", "directory"),
    [("../../x", "x"), ("/etc/cron.d/evil", "etc_cron.d_evil"), ("a\\b:c*d", "a_b_c_d"), ("..", "run"), (".hidden", "hidden"), ("ok-name_1.2", "ok-name_1.2"), ("x" * 300, "x" * 80)],
)
def test_run_names_are_one_harmless_component_inside_the_parent(tmp_path, name, directory):
    assert safe_run_name(name) == directory
    (tmp_path / directory).mkdir()
    (tmp_path / directory / "result.json").write_text("{}")  # an earlier run is kept: the next name is taken
    assert default_run_directory(tmp_path, name) == tmp_path / f"{directory}-2"


def test_resume_takes_every_option_from_the_run_and_refuses_a_finished_one(force_run):
    given = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--resume", str(force_run), "--mode", "motion"], capture_output=True, text=True)
    assert given.returncode == 2 and "error: --mode: --resume continues" in given.stderr and "drop --mode" in given.stderr
    finished = subprocess.run([sys.executable, "-m", "comorph", "optimize", "--resume", str(force_run)], capture_output=True, text=True)
    assert finished.returncode == 2 and "Traceback" not in finished.stderr and len(finished.stderr.strip().splitlines()) == 1
    assert "the run is finished (reached the iteration limit), not killed or stopped; continue from it into a new directory with --from-run" in finished.stderr


def comorph_run(*args, cwd=None):
    """The CLI's exit status, stdout and stderr (for commands that may fail)."""
    done = subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], capture_output=True, text=True, cwd=cwd)
    return done.returncode, done.stdout, done.stderr


def test_param_without_mode_edits_that_parameter(tmp_path):
    """--param and --delta alone imply --mode param: never a silent force co-design."""
    comorph_cli("optimize", "--param", "link1_length", "--delta", 0.001, "--iterations", 2, "--no-report", "--no-verify", "--out", tmp_path / "edit")
    result = json.loads((tmp_path / "edit" / "result.json").read_text())
    assert result["mode"] == "param" and result["parameter"] == "link1_length"
    assert result["final"]["design"]["link1_length"] == pytest.approx(result["initial"]["design"]["link1_length"] + 0.002, abs=1e-12)


@pytest.mark.parametrize("args", [["--mode", "force", "--param", "link1_length", "--delta", "0.001"], ["--mode", "motion", "--delta", "0.001"]])
def test_param_with_another_mode_is_refused_in_one_line(tmp_path, args):
    code, _, stderr = comorph_run("optimize", *args, "--out", tmp_path / "run")
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and "Traceback" not in stderr
    assert "edits one design parameter" in stderr and "drop --mode" in stderr
    assert not (tmp_path / "run").exists()


def test_delta_without_param_is_one_line_before_any_work(tmp_path):
    code, stdout, stderr = comorph_run("optimize", "--delta", 0.001, "--out", tmp_path / "run")
    assert code == 2 and stderr.startswith("error: --mode param needs --param NAME") and len(stderr.strip().splitlines()) == 1
    assert stdout == "" and not (tmp_path / "run").exists()


def test_stop_reason_is_in_plain_words_with_units(tmp_path):
    """The run stops on its own (no iteration limit): the line says what stopped it and what the
    last step asked for, with the actuator's unit, and no solver warning reaches the terminal."""
    code, stdout, stderr = comorph_run("optimize", "--mode", "motion", "--no-report", "--no-verify", "--out", tmp_path / "motion")
    assert code == 0, stderr
    line = next(line for line in stdout.splitlines() if line.startswith("stopped after"))
    result = json.loads((tmp_path / "motion" / "result.json").read_text())
    assert result["iterations"] < 1000 and f"stopped after {result['iterations']} of 1000 iterations: {result['stop_reason']}." in line
    assert "The last step asked for every actuator force within" in line and " N peak" in line
    for jargon in ("of the request)", "by -1%", "0.0156"):
        assert jargon not in line
    assert "UserWarning" not in stderr and "Clarabel.rs" not in stderr, stderr


def test_version_prints_the_package_version():
    assert comorph_cli("--version").strip() == f"comorph {comorph.__version__}"


def test_examples_lists_every_bundled_example_and_copies_one(tmp_path):
    from comorph.examples import example_names

    text = comorph_cli("examples")
    lines = text.splitlines()
    for name in example_names():
        line = next(line for line in lines if line.startswith(name + " "))
        assert len(line.split()) > 3  # a description follows the name
    assert "manipulator_linear" in example_names() and "section 5.1" in text and "(spec.yaml)" in text
    comorph_cli("examples", "copy", "tetrabot", cwd=tmp_path)
    assert sorted(p.name for p in (tmp_path / "tetrabot").iterdir()) == ["README.md", "both.yaml", "rolling.yaml", "rolling_continuous.yaml", "walking.yaml", "walking_continuous.yaml"]
    assert comorph.load_spec(tmp_path / "tetrabot" / "both.yaml").multi_task  # its {spec: rolling.yaml} tasks still resolve
    comorph_cli("examples", "copy", "manipulator_linear", tmp_path / "mine")
    assert (tmp_path / "mine" / "spec.yaml").read_text() == (comorph.examples.examples_directory() / "manipulator_linear" / "spec.yaml").read_text()
    for args in (["copy", "tetrabot", tmp_path / "mine"], ["copy", "no_such_robot"]):
        code, _, stderr = comorph_run("examples", *args, cwd=tmp_path)
        assert code == 2 and stderr.startswith("error: examples") and len(stderr.strip().splitlines()) == 1, stderr


def test_new_writes_a_commented_spec_that_optimize_runs(tmp_path):
    comorph_cli("new", "my_arm", cwd=tmp_path)
    path = tmp_path / "my_arm.yaml"
    text = path.read_text()
    assert text.count("\n#") > 5 and "comorph optimize my_arm.yaml" in text
    spec = comorph.load_spec(path)
    assert spec.name == "my_arm" and spec.parameters
    comorph_cli("optimize", "my_arm.yaml", "--iterations", 3, "--no-report", "--out", "run", cwd=tmp_path)
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["spec_name"] == "my_arm" and result["iterations"] >= 1
    assert result["final"]["peak_actuator_force"] < result["initial"]["peak_actuator_force"]
    assert json.loads((tmp_path / "run" / "verification.json").read_text())["holds"]
    code, _, stderr = comorph_run("new", "my_arm", cwd=tmp_path)
    assert code == 2 and "exists" in stderr and "--force" in stderr
    code, _, stderr = comorph_run("new", "../bad name", cwd=tmp_path)
    assert code == 2 and stderr.startswith("error: NAME") and len(stderr.strip().splitlines()) == 1


def test_show_gives_each_run_its_own_named_column_and_no_nan(force_run, tmp_path):
    """Two robots: a start and an end column for each, named by robot and run, blanks for the
    parameters a robot does not have."""
    comorph_cli("new", "two_link", cwd=tmp_path)
    comorph_cli("optimize", "two_link.yaml", "--iterations", 2, "--no-report", "--no-verify", "--out", "arm_run", cwd=tmp_path)
    from comorph.record.table import compared_runs, comparison_rows

    columns, design, summary = comparison_rows(compared_runs([force_run, tmp_path / "arm_run"]))
    assert [c.header for c in columns] == ["manipulator_linear: initial", "force: design optimised", "two_link: initial", "arm_run: design optimised"]
    rows = {row.label: row.cells() for row in design + summary}
    assert rows["link1_length (mm)"][2:] == ["", ""] and rows["upper_arm_length (mm)"][:2] == ["", ""]
    assert rows["upper_arm_length (mm)"][2] == "250.0"
    # A linear actuator's force to 0.1 N, a servo's torque to three significant digits.
    peaks = rows["peak actuator force (N) or servo torque (N m)"]
    initial = json.loads((force_run / "result.json").read_text())["initial"]["peak_actuator_force"]
    assert peaks[0] == f"{initial:.1f}" and len(peaks[2].replace(".", "").lstrip("0")) == 3
    wide = subprocess.run([sys.executable, "-m", "comorph", "show", str(force_run), str(tmp_path / "arm_run")], capture_output=True, text=True, env={**os.environ, "COLUMNS": "200"})
    text = wide.stdout
    assert wide.returncode == 0 and "nan" not in text and "arm_run: design" in text and "two_link: initial" in text


def test_warnings_print_as_one_project_line(capsys):
    """A spec's warning as it is; another library's on one line, cut short, saying where it came
    from; brackets in a message are text, not console markup."""
    from comorph.cli.common import show_warning
    from comorph.errors import SpecWarning

    show_warning("links[0].length = 30 looks like a unit mistake: it is in m", SpecWarning, "/x/comorph/spec.py", 1)
    show_warning("Clarabel.rs terminated\nwith status [PrimalInfeasible] " + "x" * 400, UserWarning, "/y/qpsolvers/solvers/clarabel_.py", 7)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "warning: links[0].length = 30 looks like a unit mistake: it is in m"
    assert lines[1].startswith("warning: Clarabel.rs terminated with status [PrimalInfeasible] xxx") and lines[1].endswith("... (from clarabel_; the run goes on)")
    assert len(lines) == 2 and len(lines[1]) < 400


def test_transcription_and_collocation_options_override_the_spec_and_are_recorded(tmp_path):
    out = tmp_path / "hermite"
    comorph_cli("optimize", "--transcription", "hermite", "--collocation", 2, "--iterations", 2, "--no-report", "--no-verify", "--out", out)
    task = yaml.safe_load((out / "spec.yaml").read_text())["task"]
    assert task["transcription"] == "hermite" and task["collocation"] == 2
    result = json.loads((out / "result.json").read_text())
    frames = task["frames"]
    assert len(result["x_final"]) == comorph.Run.load(out).problem.layout.size
    assert comorph.Run.load(out).problem.layout.nodes == (frames - 1) * 3 + 1  # the curve's nodes, not the frames


@pytest.mark.parametrize("args, field", [(("--collocation", 99), "--collocation"), (("--collocation", -1), "--collocation")])
def test_a_bad_collocation_option_is_one_line(args, field, tmp_path):
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", *map(str, args), "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and field in run.stderr, run.stderr
