"""Correcting a skill while it runs, end to end in real Chromium (real mouse and key events on the page):
`bt-runtime run --corrections` in MuJoCo, the running PICK taken over with the page's button, finished by
dragging and keys, Done; the tree goes on to SUCCESS; the correction is a demonstration CSV in the skill's
demos folder at the run's rate; `bt-runtime train` refits the model from demos plus the correction, and a
tree runs with that refit model (loaded as it was trained, not trained again)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from page_driver import CHROMIUM, TeachPage, corrections_run
from test_teach_pick import RUN_SEED, TREE, guide_pick

from skills.demos import load_demos
from skills.model_io import read_metadata

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package: chromium)")

ROOT = Path(__file__).resolve().parents[2]
RATE = 100


@pytest.mark.slow
def test_a_running_pick_taken_over_on_the_page_is_kept_and_refits_the_model(tmp_path):
    demos, models = tmp_path / "demos", tmp_path / "models"
    shutil.copytree(ROOT / "data" / "demos" / "pick", demos / "pick")
    scripted = len(list((demos / "pick").glob("*.csv")))
    env = {"BT_RUNTIME_DEMOS": str(demos), "BT_RUNTIME_MODELS": str(models)}
    tree = tmp_path / "taught_pick.yaml"
    tree.write_text(TREE.format(common=ROOT / "trees" / "common.yaml"))
    options = ("--seed", str(RUN_SEED), "--include-dir", str(ROOT / "trees"), "--rate", str(RATE))
    with corrections_run(tree, *options, env=env) as (url, proc), TeachPage(url) as page:
        page.page.wait_for("teach.state.skill === 'pick' && teach.state.samples > 30 && "
                           "!document.getElementById('takeover').disabled", timeout=300)
        page.click_button("takeover")
        page.page.wait_for("teach.state.phase === 'correcting'", timeout=30)
        assert page.page.evaluate("document.getElementById('done').disabled") is False
        guide_pick(page)
        page.click_button("done")
        out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, out[-2000:] + err[-3000:]
    assert "taught_pick: SUCCESS" in err   # IsHolding after the corrected pick, then HOME

    kept = sorted((demos / "pick").glob("pick_correction_*.csv"))
    assert [f.name for f in kept] == ["pick_correction_000.csv"]
    demo = load_demos(kept[0])[0]
    assert np.allclose(np.diff(demo.t), 1 / RATE, atol=1e-6)   # the run's tick rate, Table 4.2's range
    assert demo.y[0, 7] > 800 and demo.y[-1, 7] < 500            # from the skill's start, open; ends on the cube

    model = models / "pick_dmp.npz"
    full = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    trained = subprocess.run([sys.executable, "-m", "bt_runtime", "train", "pick", "--method", "dmp", "--demos",
                              str(demos / "pick"), "--out", str(model)], env=full, capture_output=True, text=True)
    assert trained.returncode == 0, trained.stderr
    assert len(read_metadata(model)["demo_hashes"]) == scripted + 1   # the demos and the correction
    stamp = model.stat().st_mtime_ns
    run = subprocess.run([sys.executable, "-m", "bt_runtime", "run", str(tree), "--robot", "sim", *options[:4]],
                         env=full, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert model.stat().st_mtime_ns == stamp and "training pick" not in run.stderr   # the refit model, loaded
