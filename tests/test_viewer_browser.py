"""The viewer's HTML pages in a real headless Chromium, loaded from file:// with the network off.

Checks that a page renders (no JavaScript error, a canvas that is not blank, each layer of the
scene visibly drawn), that its animation shows the scene's objects frame by frame, and saves
the README screenshots. Needs Debian's ``chromium`` (``apt-get update && apt-get install -y
chromium``; ``.ci/run`` installs it): without it these tests are skipped, except in CI
(``CI=true``) where they fail (the session's ``browser`` fixture, ``conftest.py``). Set
``ROBUST_CENTROIDAL_FIGURES=docs/figures`` to write the screenshots there (default: a temporary
folder).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from robust_centroidal.viewer import (
    build_plan_scene,
    build_trial_scene,
    export_html,
    trial_from_result,
)

pytestmark = [pytest.mark.browser, pytest.mark.integration]

VIEWPORT = {"width": 1280, "height": 800}
#: Pixels that must change when one layer of the scene is hidden (the layer is drawn).
MIN_LAYER_PIXELS = 300


@pytest.fixture(scope="module")
def figures(tmp_path_factory) -> Path:
    folder = os.environ.get("ROBUST_CENTROIDAL_FIGURES")
    path = Path(folder) if folder else tmp_path_factory.mktemp("figures")
    path.mkdir(parents=True, exist_ok=True)
    return path


class Page:
    """A viewer page open in Chromium, offline, with its console errors and requests."""

    def __init__(self, browser, path: Path) -> None:
        self.context = browser.new_context(viewport=VIEWPORT, offline=True)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("requestfailed", lambda r: self.errors.append(f"request failed: {r.url}"))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(path.as_uri())
        self.page.wait_for_function(
            "() => window.viewer !== undefined && viewer.animator.actions.length > 0",
            timeout=120_000,
        )

    def seek(self, t: float) -> None:
        self.page.evaluate(
            "t => { viewer.animator.pause(); viewer.animator.seek(t); viewer.set_dirty(); }", t
        )
        self._rendered()

    def _rendered(self) -> None:
        self.page.evaluate(
            "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
        )

    def shown(self, names: list[str]) -> list[str]:
        """Those of the scene objects ``names`` that the page shows now."""
        return self.page.evaluate(
            """names => names.filter(n =>
                viewer.scene_tree.find(['meshcat', ...n.split('/')]).object.visible)""",
            names,
        )

    def position(self, name: str) -> np.ndarray:
        return np.array(
            self.page.evaluate(
                "n => viewer.scene_tree.find(['meshcat', ...n.split('/')]).object.position"
                ".toArray()",
                name,
            )
        )

    def set_visible(self, names: list[str], visible: bool) -> None:
        self.page.evaluate(
            """([names, v]) => { for (const n of names)
                viewer.scene_tree.find(['meshcat', ...n.split('/')]).object.visible = v;
                viewer.set_dirty(); }""",
            [names, visible],
        )
        self._rendered()

    def screenshot(self, path: Path | None = None) -> np.ndarray:
        from io import BytesIO

        from PIL import Image

        png = self.page.screenshot(path=str(path) if path else None)
        return np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(float)

    def close(self) -> None:
        self.context.close()


def _changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.sum(np.abs(a - b).sum(axis=-1) > 30))


def _check_rendered(image: np.ndarray) -> None:
    """Not blank: varied pixels and many distinct colours over the canvas."""
    assert image.shape[:2] == (VIEWPORT["height"], VIEWPORT["width"])
    assert image.std(axis=(0, 1)).max() > 20
    colours = np.unique((image // 16).reshape(-1, 3), axis=0)
    assert len(colours) > 50


def _check_layers(page: Page, image: np.ndarray, layers: dict[str, list[str]]) -> None:
    """Hiding each layer changes the picture: every layer is drawn on the canvas."""
    for layer, names in layers.items():
        assert names, layer
        page.set_visible(names, False)
        changed = _changed_pixels(image, page.screenshot())
        page.set_visible(names, True)
        assert changed > MIN_LAYER_PIXELS, f"{layer}: {changed} pixels"


def _frame_time(scene, k: int) -> float:
    """Mid-way between frames k and k+1: discrete tracks hold frame k's value there."""
    return (k + 0.5) * scene.frame_dt


@pytest.mark.slow
def test_plan_page_renders_offline_and_animates(browser, tmp_path, figures, wb_plan):
    import pinocchio as pin

    from robust_centroidal.viewer.render import _visual_model

    scene = build_plan_scene(wb_plan)
    path = export_html(scene, tmp_path / "plan.html")
    page = Page(browser, path)
    try:
        kinds = ("force", "friction_pyramid", "backoff_pyramid")
        names = {k: [t.name for t in scene.tracks() if t.kind == k] for k in kinds}
        model, visual = _visual_model("solo12")
        data, gdata = model.createData(), pin.GeometryData(visual)
        base = visual.getGeometryId("base_link_0")

        def base_position(k: int) -> np.ndarray:
            pin.forwardKinematics(model, data, wb_plan.q[k])
            pin.updateGeometryPlacements(model, data, visual, gdata)
            return gdata.oMg[base].translation.copy()

        for k in (0, 30, 80, 120, scene.n_frames - 2):
            page.seek(_frame_time(scene, k))
            for kind in kinds:
                assert sorted(page.shown(names[kind])) == sorted(scene.visible(kind, k)), (kind, k)
            midway = 0.5 * (base_position(k) + base_position(k + 1))
            np.testing.assert_allclose(
                page.position("plan/robot/visuals/base_link_0"), midway, atol=1e-5
            )
        k = 80
        page.seek(_frame_time(scene, k))
        image = page.screenshot(figures / "view_plan.png")
        _check_rendered(image)
        page.seek(_frame_time(scene, 20))
        assert _changed_pixels(image, page.screenshot()) > 2000  # the robot moved
        page.seek(_frame_time(scene, k))
        _check_layers(
            page,
            image,
            {
                "robot": ["plan/robot"],
                "forces": names["force"],
                "friction pyramids": names["friction_pyramid"],
                "backed-off pyramids": scene.visible("backoff_pyramid", k),
                "CoM ellipsoids": [e.name for e in scene.ellipsoids],
            },
        )
        assert page.errors == []
        assert all(u.startswith(("file:", "data:", "blob:")) for u in page.requests)
    finally:
        page.close()


@pytest.mark.slow
def test_trial_page_renders_offline_and_animates(browser, tmp_path, figures, wb_plan, trial_result):
    scene = build_trial_scene(trial_from_result(trial_result), plan=wb_plan)
    path = export_html(scene, tmp_path / "trial.html")
    page = Page(browser, path)
    try:
        kinds = ("force", "planned_force", "friction_pyramid", "slip", "push")
        names = {k: [t.name for t in scene.tracks() if t.kind == k] for k in kinds}
        push_frames = [j for j in range(scene.n_frames - 1) if scene.count("push", j)]
        # the screenshot: during the push, where most feet slip (mid-trial if it fell before)
        k = max(push_frames, key=lambda j: (scene.count("slip", j), -j), default=None)
        k = scene.n_frames // 2 if k is None else k
        checked = {0, scene.n_frames // 3, k, scene.n_frames - 2}
        if push_frames:
            checked |= {push_frames[0] - 1, push_frames[0], push_frames[-1] + 1}
        for j in sorted(j for j in checked if 0 <= j <= scene.n_frames - 2):
            page.seek(_frame_time(scene, j))
            for kind in kinds:
                assert sorted(page.shown(names[kind])) == sorted(scene.visible(kind, j)), (kind, j)
        page.seek(_frame_time(scene, k))
        image = page.screenshot(figures / "view_trial.png")
        _check_rendered(image)
        layers = {
            "measured robot": ["trial/robot"],
            "planned robot": ["trial/planned_robot"],
            "debris": [b.name for b in scene.boxes],
        }
        for kind, layer in (("force", "forces"), ("push", "push"), ("slip", "slipping feet")):
            if scene.count(kind, k):
                layers[layer] = scene.visible(kind, k)
        _check_layers(page, image, layers)
        assert page.errors == []
        assert all(u.startswith(("file:", "data:", "blob:")) for u in page.requests)
    finally:
        page.close()
