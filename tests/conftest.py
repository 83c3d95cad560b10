"""Shared fixtures: robot models, plans, trials and the browser are expensive, build them once.

Session fixtures are shared by every module that asks for them: plans are immutable
(:class:`~robust_centroidal.plans.motion.MotionPlan`), the shared trial's series are made
read-only here, and the other shared objects (planning outcomes) are read, never written.

Tiers: a test that plans a whole-body motion through the pipeline (``plan_motion(...,
whole_body=True)``, a campaign or the CLI with the real planner, or a fixture that does), that
simulates more than a few seconds, that starts a browser or worker processes, or that takes
more than about two seconds of CPU is marked ``slow``. ``bash scripts/test.sh -m "not slow"``
runs the fast tier; ``bash scripts/test.sh`` runs everything.
"""

from __future__ import annotations

import os
import shutil

import pytest

from robust_centroidal.config.planner import load_config
from robust_centroidal.robot.model import load_robot

#: Flags for Chromium in a container without GPU or display (software WebGL).
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture(scope="session")
def solo12():
    return load_robot("solo12")


@pytest.fixture(scope="session")
def solo12_one_step_plan(solo12):
    """Contact plan of one trot step of Solo12 (the gait defaults)."""
    from robust_centroidal.contact.gaits import GaitParams, make_contact_plan

    return make_contact_plan(GaitParams(n_steps=1), solo12.feet0, solo12.feet)


@pytest.fixture(scope="session")
def trot_config():
    return load_config("solo12_trot")


@pytest.fixture(scope="session")
def whole_body():
    """``whole_body(config_name, mode)``: the PlanningOutcome of the whole-body pipeline (paper
    Fig. 1) for a shipped config, planned once per session (read it, never write it)."""
    from robust_centroidal.pipeline import plan_motion

    outcomes = {}

    def outcome(name: str, mode: str):
        if (name, mode) not in outcomes:
            outcomes[name, mode] = plan_motion(load_config(name), mode=mode, whole_body=True)
        return outcomes[name, mode]

    return outcome


@pytest.fixture(scope="session")
def session_dir(tmp_path_factory, worker_id):
    """The temporary folder of the whole test session, shared by its ``pytest -n`` workers:
    what one worker makes there under a file lock, the others read."""
    root = tmp_path_factory.getbasetemp()
    return root if worker_id == "master" else root.parent


@pytest.fixture(scope="session")
def wb_plan_file(session_dir):
    """``plan --config solo12_trot --mode stochastic --whole-body``: (exit code, plan file).

    Planned once per test session, not once per ``pytest -n`` worker: the first worker to ask
    plans it into :func:`session_dir` under a file lock, the others read it.
    """
    from filelock import FileLock

    from robust_centroidal.cli import main

    path, code_file = session_dir / "shared_wb" / "wb.npz", session_dir / "shared_wb" / "exit_code"
    with FileLock(str(session_dir / "shared_wb.lock")):
        if not code_file.exists():
            path.parent.mkdir(exist_ok=True)
            argv = ["plan", "--config", "solo12_trot", "--mode", "stochastic", "--whole-body"]
            code_file.write_text(str(main([*argv, "--out", str(path)])))
        return int(code_file.read_text()), path


@pytest.fixture(scope="session")
def wb_plan(wb_plan_file):
    """Stochastic whole-body trot plan (1.65 s, 165 intervals), read from ``wb_plan_file``."""
    from robust_centroidal.plans.file_format import load_plan

    code, path = wb_plan_file
    assert code == 0
    return load_plan(path, whole_body=True)


@pytest.fixture(scope="session")
def nominal_wb_trot(whole_body):
    """The nominal whole-body 1.65 s trot (no feedback gains: controllers design TV-LQR ones)."""
    outcome = whole_body("solo12_trot", "nominal")
    assert outcome.converged
    return outcome.plan


@pytest.fixture(scope="session")
def trial_result(wb_plan):
    """Trial of ``wb_plan`` in the debris scenario, seed 3 (its series read-only)."""
    from robust_centroidal.sim import run_trial, scenario_for

    result = run_trial(wb_plan, scenario_for(wb_plan.gait_type, "debris"), seed=3)
    for series in result.series.values():
        series.setflags(write=False)
    return result


@pytest.fixture(scope="session")
def browser():
    """A headless Chromium (Debian's ``chromium``) driven by Playwright, one per session.

    Without Chromium the browser tests are skipped, except in CI (``CI=true``), where they fail.
    """
    executable = shutil.which("chromium") or shutil.which("chromium-browser")
    if executable is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is missing in CI (.ci/run installs it: apt-get install chromium)")
        pytest.skip("chromium not found; install it: apt-get update && apt-get install -y chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, headless=True, args=CHROMIUM_FLAGS)
        yield b
        b.close()


def pytest_collection_modifyitems(config, items):
    """Run the docs pages first, the costliest first, then the other modules that hold ``slow``
    tests, each module's tests kept together and in order, then the rest: the workers of
    ``pytest -n`` (``--dist worksteal``: one runs the list from the front, the other steals
    from its back) then meet on short tests instead of one of them finishing a long page alone
    (a stable sort: collection order otherwise)."""
    slow_modules = {item.module.__name__ for item in items if item.get_closest_marker("slow")}

    def key(item):
        page = item.callspec.params.get("page") if hasattr(item, "callspec") else None
        if page is not None and hasattr(item.module, "page_cost"):
            return (0, -item.module.page_cost(page))
        return (1 if item.module.__name__ in slow_modules else 2, 0)

    items.sort(key=key)
