"""3-D viewer of plans and trials (meshcat): scenes as data, rendered to one offline HTML page.

``build_scene(plan | trial) -> Scene`` says what is shown where in every frame (pure arrays,
:mod:`.scene`); ``export_html(scene, path)`` / ``scene_html(scene)`` render it with meshcat into
one self-contained page, ``serve(scene)`` into a live meshcat server (:mod:`.render`).
"""

from .render import export_html, scene_commands, scene_html, serve
from .scene import (
    Scene,
    SceneOptions,
    build_plan_scene,
    build_scene,
    build_trial_scene,
    combine_scenes,
)
from .sources import TrialData, load_trial, load_viewable, trial_from_result

__all__ = [
    "Scene",
    "SceneOptions",
    "TrialData",
    "build_plan_scene",
    "build_scene",
    "build_trial_scene",
    "combine_scenes",
    "export_html",
    "load_trial",
    "load_viewable",
    "scene_commands",
    "scene_html",
    "serve",
    "trial_from_result",
]
