"""Model files, metrics against hand-computed values, and the CLI commands."""

import argparse
import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from synth import reaches, shake, write_csv, write_demos

import skills
from skills import metrics
from skills.cli import register
from skills.model_file import FORMAT_VERSION


@pytest.mark.parametrize("cls", [skills.DMP, skills.GMMGMR, skills.RhythmicDMP, skills.Replay])
def test_model_roundtrip(tmp_path, cls):
    demos = [shake()] if cls is skills.RhythmicDMP else reaches(3)
    model = cls().fit(demos)
    path = tmp_path / "sub" / "m.npz"
    model.save(path, skill="pick")
    loaded = skills.load_model(path)
    assert type(loaded) is cls and loaded.skill == "pick"
    assert np.allclose(model.generate().y, loaded.generate().y, rtol=0, atol=1e-12)
    meta = skills.read_metadata(path)
    assert meta["format_version"] == FORMAT_VERSION and meta["method"] == cls.method
    # every demonstration given, also for the replay (which uses one): the library's cache compares them all
    assert meta["demo_hashes"] == [d.sha256 for d in demos] and meta["training_time"] > 0
    assert {"numpy", "scipy", "scikit-learn"} <= set(meta["versions"])
    assert [p.name for p in path.parent.iterdir()] == ["m.npz"]  # no temporary left behind


def test_bad_model_files(tmp_path):
    model = skills.DMP().fit(reaches(2))
    good = tmp_path / "good.npz"
    model.save(good)
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(good.read_bytes()[:200])
    text = tmp_path / "text.npz"
    text.write_text("hello")
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.zeros(3))
    data = dict(np.load(good))
    meta = json.loads(str(data["__meta__"]))
    meta["format_version"] = 99
    data["__meta__"] = np.array(json.dumps(meta))
    other = tmp_path / "other.npz"
    np.savez(other, **data)
    del data["weights"]
    data["__meta__"] = np.array(json.dumps({**meta, "format_version": FORMAT_VERSION}))
    partial = tmp_path / "partial.npz"
    np.savez(partial, **data)
    bc = skills.BehaviorCloning(max_iter=2).fit(reaches(2))
    bc.save(tmp_path / "bc.npz")
    data = dict(np.load(tmp_path / "bc.npz"))
    meta = json.loads(str(data["__meta__"]))
    del meta["hyperparameters"]["frame"]  # a BC model saved before its frame became a hyperparameter
    data["__meta__"] = np.array(json.dumps(meta))
    older = tmp_path / "older.npz"
    np.savez(older, **data)
    for path, message in [(tmp_path / "missing.npz", "no such model file"), (corrupt, "not a model file"),
                          (text, "not a model file"), (plain, "no __meta__"), (other, "format version 99"),
                          (partial, "incomplete"), (older, "older version of bc \\(no hyperparameter frame\\)")]:
        with pytest.raises(skills.ModelError, match=message) as err:
            skills.load_model(path)
        assert str(err.value).startswith(str(path))


def test_metrics_hand_computed():
    t = np.linspace(0, 1, 1001)
    zeros = np.zeros_like(t)
    quat = np.tile([0, 0, 0, 1.0], (len(t), 1))
    ref = skills.Demo.from_arrays(t, np.column_stack([t, zeros, zeros, quat]), pose=True)
    # shifted by 3 mm in y, rotated by 2 deg about z: RMSE, endpoint and Hausdorff are 3 mm and 2 deg
    rot = Rotation.from_euler("z", 2, degrees=True).as_quat()
    gen = skills.Demo.from_arrays(t, np.column_stack([t, zeros + 0.003, zeros, np.tile(rot, (len(t), 1))]), pose=True)
    row = metrics.compare(gen, ref, training_time=1.5)
    assert row["RMSE_pos"] == pytest.approx(0.003) and row["EE_pos"] == pytest.approx(0.003)
    assert row["d_H"] == pytest.approx(0.003) and row["RMSE_ori"] == pytest.approx(2.0)
    assert row["EE_ori"] == pytest.approx(2.0) and row["t_train"] == 1.5
    assert row["J_acc"] == pytest.approx(0.0, abs=1e-9) and row["J_jerk"] == pytest.approx(0.0, abs=1e-9)  # a straight line at constant speed
    # jerk of x = t^3 is 6: integral over [0, 1] of 36 is 36; of sin(w t) over k periods: w^6 T / 2
    assert metrics.jerk(t, t[:, None] ** 3) == pytest.approx(36.0, rel=5e-3)
    w = 2 * np.pi
    assert metrics.jerk(t, np.sin(w * t)[:, None]) == pytest.approx(w**6 / 2, rel=1e-2)  # finite differences at the ends
    # Hausdorff of two point sets worked out by hand
    assert metrics.hausdorff(np.array([[0, 0], [1, 0]]), np.array([[0, 1], [3, 0]])) == pytest.approx(2.0)


def run_cli(argv):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.slow
def test_cli_train_and_evaluate(tmp_path, capsys):
    demo_dir = tmp_path / "demos"
    write_demos(demo_dir, reaches(3))
    out = tmp_path / "pick_dmp.npz"
    assert run_cli(["train", "pick", "--method", "dmp", "--demos", str(demo_dir), "--out", str(out),
                    "--n-basis", "30"]) == 0
    model = skills.load_model(out)
    assert model.hyperparameters["n_basis"] == 30 and model.skill == "pick"
    with pytest.raises(skills.SkillError, match="--n-basis does not apply to --method gmm"):
        run_cli(["train", "pick", "--method", "gmm", "--demos", str(demo_dir), "--out", str(out), "--n-basis", "3"])
    assert run_cli(["train", "pick", "--method", "bc", "--demos", str(demo_dir), "--out", str(out),
                    "--param", "hidden=8,4", "--param", "max_iter=3", "--param", "trim=false"]) == 0
    meta = skills.read_metadata(out)["hyperparameters"]
    assert meta["hidden"] == [8, 4] and meta["max_iter"] == 3 and meta["trim"] is False
    for bad, message in ((["--param", "alpha=x"], "--param alpha=x: expected a finite number"),
                         (["--param", "hidden=8"], "'hidden' is not a hyperparameter of dmp"),
                         (["--param", "alpha=-1"], "dmp: alpha must be > 0"),
                         (["--param", "n_basis=3", "--n-basis", "4"], "both given"),
                         (["--param", "alpha"], "expected NAME=VALUE")):
        with pytest.raises(skills.SkillError, match=re.escape(message)):
            run_cli(["train", "pick", "--method", "dmp", "--demos", str(demo_dir), "--out", str(out), *bad])
    with pytest.raises(skills.DemoError, match="no such file"):
        run_cli(["train", "pick", "--method", "dmp", "--demos", str(tmp_path / "x"), "--out", str(out)])
    capsys.readouterr()
    with pytest.raises(skills.SkillError, match="'n_basis' is not a hyperparameter of gmm"):
        run_cli(["evaluate-skill", "pick", "--demos", str(demo_dir), "--param", "gmm.n_basis=3"])
    assert run_cli(["evaluate-skill", "pick", "--demos", str(demo_dir), "--json", str(tmp_path / "t.json"),
                    "--plots", str(tmp_path / "plots"), "--param", "dmp.n_basis=20", "--param", "fit_dt=0.02",
                    "--param", "max_iter=5"]) == 0
    printed = capsys.readouterr().out
    header = printed.splitlines()[1].split()
    assert header == ["method", *metrics.COLUMNS]
    assert [line.split()[0] for line in printed.splitlines()[2:5]] == ["BC", "DMP", "GMM"]
    table = json.loads((tmp_path / "t.json").read_text())
    settings = table["hyperparameters"]
    assert settings["DMP"]["n_basis"] == 20 and settings["BC"]["max_iter"] == 5
    assert {row["fit_dt"] for row in settings.values()} == {0.02} and "n_basis" not in settings["GMM"]
    assert set(table["rows"]) == {"BC", "DMP", "GMM"} and table["rows"]["DMP"]["EE_pos"] < 1e-4
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == sorted(
        f"pick_{m}_{k}.png" for m in ("BC", "DMP", "GMM") for k in ("planes", "series"))


def test_train_and_evaluate_take_the_skills_own_hyperparameters_under_the_command_lines(tmp_path, capsys):
    demo_dir = tmp_path / "demos"
    write_demos(demo_dir, reaches(3))
    (demo_dir / "hyperparameters.yaml").write_text("dmp: {n_basis: 12, alpha: 20}\n")
    out = tmp_path / "m.npz"
    assert run_cli(["train", "pick", "--method", "dmp", "--demos", str(demo_dir), "--out", str(out),
                    "--n-basis", "30"]) == 0
    meta = skills.read_metadata(out)["hyperparameters"]
    assert meta["n_basis"] == 30 and meta["alpha"] == 20    # the flag over the file, the rest the file's
    assert run_cli(["evaluate-skill", "pick", "--demos", str(demo_dir), "--methods", "dmp",
                    "--json", str(tmp_path / "t.json")]) == 0
    assert json.loads((tmp_path / "t.json").read_text())["hyperparameters"]["DMP"]["n_basis"] == 12
    assert "DMP with n_basis=12, alpha=20" in capsys.readouterr().out


def test_docs_list_every_hyperparameter():
    from pathlib import Path

    from skills.params import hyperparameters

    table = {line.split("|")[1].strip(): line.split("|")[2] for line in
             (Path(__file__).parents[2] / "docs" / "skills.md").read_text().splitlines()
             if line.startswith("| ") and line.count("|") == 3}
    for method, cls in skills.METHODS.items():
        listed = {name.strip() for name in table[method].split(",")} | {"fit_dt", "trim", "min_idle", "correction_weight"}
        assert listed == set(hyperparameters(cls)), method


def test_every_method_is_named_once_for_the_library_and_the_skill_node():
    import skills.nodes  # noqa: F401 - registers Skill
    from bt_runtime.core.registry import REGISTRY

    assert all(cls.method == name for name, cls in skills.METHODS.items())   # a model file names its class
    method = REGISTRY.get("Skill").params["method"]
    assert tuple(method.choices) == skills.METHOD_NAMES == tuple(skills.METHODS)


def test_oscillation_metrics_measure_frequency_and_amplitude_under_a_lift():
    from skills.preprocess import resample
    from skills.rhythmic import measure_oscillation

    demo = resample(shake(freq=2.3, amp=0.006), 0.01)
    lifted = demo.y.copy()
    lifted[:, 2] += 0.05 * np.clip(demo.t / 1.0, 0, 1)  # a 5 cm lift under the shake
    f, a = measure_oscillation(demo.t, lifted[:, :3])
    assert f == pytest.approx(2.3, abs=0.02) and a == pytest.approx(0.006, rel=0.1)
    slower = resample(shake(freq=2.0, amp=0.004, seed=1), 0.01)
    row = metrics.compare_rhythmic(slower, demo)
    assert row["f_err"] == pytest.approx(0.3, abs=0.03) and row["A_err"] == pytest.approx(0.002, abs=0.0005)


def test_evaluate_skill_methods_and_markdown_between_markers(tmp_path, capsys):
    demo_dir = tmp_path / "demos"
    demo_dir.mkdir()
    for i, f in enumerate((2.0, 2.2, 2.4)):
        write_csv(demo_dir / f"s{i}.csv", shake(freq=f, amp=0.01, seed=i))
    doc = tmp_path / "doc.md"
    doc.write_text("# title\n\n<!-- evaluate-skill shake: begin (generated by --markdown: do not edit) -->\nold\n"
                   "<!-- evaluate-skill shake: end -->\n\nafter\n")
    for _ in range(2):  # a second run replaces the block instead of adding one
        assert run_cli(["evaluate-skill", "shake", "--demos", str(demo_dir), "--methods", "rhythmic,replay",
                        "--markdown", str(doc)]) == 0
    text = doc.read_text()
    assert text.count("evaluate-skill shake: begin") == 1 and "old" not in text and text.endswith("after\n")
    rows = [line for line in text.splitlines() if line.startswith("| RHYTHMIC") or line.startswith("| REPLAY")]
    assert len(rows) == 2
    header = next(line for line in text.splitlines() if line.startswith("| method"))
    assert header.split("|")[2:-1] == [f" {c} " for c in metrics.RHYTHMIC_COLUMNS]
    rhythmic_f_err = float(rows[0].split("|")[3])
    assert rhythmic_f_err < 0.25  # the mean of the other two is 0.1 to 0.2 Hz off the held-out one
    with pytest.raises(skills.SkillError, match="unknown spline"):
        run_cli(["evaluate-skill", "shake", "--demos", str(demo_dir), "--methods", "dmp,spline"])


@pytest.mark.parametrize("method, item, message", [
    ("bc", "seed=-1", "bc: seed must be >= 0"), ("bc", "hidden=0", "bc: hidden must be one or more positive"),
    ("bc", "max_iter=0", "bc: max_iter must be >= 1"), ("dmp", "n_basis=1.5", "n_basis=1.5: expected an integer"),
    ("gmm", "trim=maybe", "trim=maybe: expected true or false"), ("dmp", "fit_dt=0", "dmp: fit_dt must be > 0")])
def test_bad_param_is_one_message_naming_it(method, item, message):
    # each refused before any training, as evaluate-skill builds the learners first
    from skills.params import parse_params

    with pytest.raises(skills.SkillError, match=re.escape(message)):
        skills.METHODS[method](**parse_params([item], {method: skills.METHODS[method]}, "train")[method])


def test_fit_dt_beyond_the_demos_is_refused():
    with pytest.raises(skills.SkillError, match="fit_dt 3 s is more than a quarter of the shortest"):
        skills.DMP(fit_dt=3.0).fit(reaches(2))
