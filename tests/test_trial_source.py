"""Trial files name the robot and the plan they came from, and ``view`` draws that robot."""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from robust_centroidal.cli import main
from robust_centroidal.errors import ConfigError
from robust_centroidal.plans.file_format import load_plan, plan_source, save_plan, save_trial_file
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim.synthetic import standing_plan
from robust_centroidal.viewer import build_trial_scene, load_trial

pytestmark = pytest.mark.integration

GO1_CONFIG = {"name": "go1_stand", "robot": "go1", "gait": {"type": "stand"}}


def _meta(path) -> dict:
    with np.load(path) as data:
        return json.loads(str(data["meta"]))


def _visual_meshes(page: str) -> list[str]:
    """Paths of the robot meshes a page written by ``view --html`` draws."""
    import umsgpack

    match = re.search(r"var commands = (\[.*?\]);\n", page, flags=re.S)
    assert match, "no command list in the page"
    commands = [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(match.group(1))]
    return [c["path"] for c in commands if c["type"] == "set_object" and "/visuals/" in c["path"]]


def _n_visuals(name: str) -> int:
    """Number of ``<visual>`` elements of a robot's URDF (read with ElementTree, independently
    of the viewer and of Pinocchio's geometry reader)."""
    import xml.etree.ElementTree as ET

    urdf = Path(load_robot(name).urdf_path).resolve()
    return len(ET.parse(urdf).getroot().findall("link/visual"))


@pytest.fixture(scope="module")
def go1_trial(tmp_path_factory):
    """A 30 ms standing trial of Go1 written by ``simulate`` (Go1 and Solo12 both have nq = 19:
    a viewer that ignored the robot name would draw a Solo12 without an error)."""
    folder = tmp_path_factory.mktemp("go1")
    plan = standing_plan(load_robot("go1"), n_intervals=3)
    plan = dataclasses.replace(plan, meta={"config": GO1_CONFIG, "mode": "synthetic"})
    plan_path = save_plan(plan, folder / "plan.npz")
    trial_path = folder / "t.npz"
    assert main(["simulate", str(plan_path), "--seed", "0", "--out", str(trial_path)]) == 0
    return trial_path


def test_simulate_writes_the_robot_and_the_plan_into_the_trial_meta(go1_trial):
    meta = _meta(go1_trial)
    assert meta["robot"] == "go1"
    payload = json.dumps({"config": GO1_CONFIG, "mode": "synthetic"}, sort_keys=True)
    digest = hashlib.sha256(payload.encode()).hexdigest()[:16]
    assert meta["plan"] == {"config": "go1_stand", "mode": "synthetic", "config_hash": digest}
    # the trial's own entries are all still there
    assert {"seed", "scenario", "disturbance", "metrics", "controller"} <= set(meta)
    assert meta["seed"] == 0 and meta["scenario"]["name"] == "flat"


def test_plan_source_of_a_plan_without_config_names_nothing():
    plan = standing_plan(load_robot("solo12"), n_intervals=2)
    bare = dataclasses.replace(plan, meta={})
    assert plan_source(bare) == {
        "robot": None,
        "plan": {"config": None, "mode": None, "config_hash": None},
    }
    # the hash follows the config: another value, another hash
    a = plan_source(dataclasses.replace(plan, meta={"config": GO1_CONFIG, "mode": "nominal"}))
    other = {**GO1_CONFIG, "gait": {"type": "trot"}}
    b = plan_source(dataclasses.replace(plan, meta={"config": other, "mode": "nominal"}))
    assert a["plan"]["config_hash"] != b["plan"]["config_hash"]


@pytest.mark.slow
def test_view_draws_the_robot_the_trial_names(go1_trial, tmp_path, capsys):
    trial = load_trial(go1_trial)
    assert trial.robot == "go1"
    assert [r.robot for r in build_trial_scene(trial).robots] == ["go1"]
    assert [r.robot for r in build_trial_scene(trial, robot="solo12").robots] == ["solo12"]
    page = tmp_path / "go1.html"
    assert main(["view", str(go1_trial), "--html", str(page)]) == 0
    meshes = _visual_meshes(page.read_text())
    assert len(meshes) == _n_visuals("go1") != _n_visuals("solo12")
    assert "does not name its robot" not in capsys.readouterr().err
    # --robot still overrides the file
    page = tmp_path / "solo12.html"
    assert main(["view", str(go1_trial), "--robot", "solo12", "--html", str(page)]) == 0
    assert len(_visual_meshes(page.read_text())) == _n_visuals("solo12")


def test_view_of_an_old_trial_file_without_a_robot(go1_trial, tmp_path, capsys):
    """Files written before the robot name: --robot works; without it they draw Solo12 as
    before, with a note saying so, and a robot of another size is the one-line error of old."""
    with np.load(go1_trial) as data:
        series = {k: data[k] for k in data.files if k != "meta"}
    meta = {k: v for k, v in _meta(go1_trial).items() if k not in ("robot", "plan")}
    old = save_trial_file(series, meta, tmp_path / "old.npz")
    assert load_trial(old).robot is None
    page = tmp_path / "old.html"
    assert main(["view", str(old), "--robot", "go1", "--html", str(page)]) == 0
    assert len(_visual_meshes(page.read_text())) == _n_visuals("go1")
    capsys.readouterr()
    assert main(["view", str(old), "--html", str(page)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"note: {old} does not name its robot; drawing solo12 (pass --robot NAME)"]
    assert len(_visual_meshes(page.read_text())) == _n_visuals("solo12")
    # a Solo8 trial (nq = 15) drawn as the default Solo12 (nq = 19): the one-line error
    solo8 = standing_plan(load_robot("solo8"), n_intervals=3)
    plan_path = save_plan(solo8, tmp_path / "solo8_plan.npz")
    trial_path = tmp_path / "solo8.npz"
    assert main(["simulate", str(plan_path), "--out", str(trial_path)]) == 0
    with np.load(trial_path) as data:
        series = {k: data[k] for k in data.files if k != "meta"}
    meta = {k: v for k, v in _meta(trial_path).items() if k not in ("robot", "plan")}
    old8 = save_trial_file(series, meta, tmp_path / "old8.npz")
    capsys.readouterr()
    assert main(["view", str(old8), "--html", str(tmp_path / "old8.html")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and err[-1].startswith("error: trial/robot: configurations have 15")
    assert main(["view", str(trial_path), "--html", str(tmp_path / "new8.html")]) == 0


def test_view_refuses_a_plan_of_another_robot(go1_trial, tmp_path, capsys):
    solo12_plan = save_plan(standing_plan(load_robot("solo12"), n_intervals=3), tmp_path / "p.npz")
    with pytest.raises(ConfigError, match="trial of go1, the plan is of solo12"):
        build_trial_scene(load_trial(go1_trial), plan=load_plan(solo12_plan))
    capsys.readouterr()
    html = str(tmp_path / "v.html")
    assert main(["view", str(go1_trial), "--plan", str(solo12_plan), "--html", html]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a trial of go1, the plan is of solo12" in err[0]


def test_every_trial_result_names_its_robot_and_plan(tmp_path):
    """Campaign workers write trial files through ``save_trial``: their meta names the source
    too (the same entries as ``plan_source``)."""
    from robust_centroidal.sim import run_trial, save_trial, scenario_for

    plan = standing_plan(load_robot("go1"), n_intervals=3)
    plan = dataclasses.replace(plan, meta={"config": GO1_CONFIG, "mode": "synthetic"})
    result = run_trial(plan, scenario_for(plan.gait_type, "flat", plan.robot), seed=0)
    meta = _meta(save_trial(result, tmp_path / "t.npz"))
    assert meta["robot"] == "go1"
    assert meta["plan"] == plan_source(plan)["plan"]
    assert meta["plan"]["config"] == "go1_stand" and len(meta["plan"]["config_hash"]) == 16
