"""env: inspection scenes, the arm's collision geometry and compiled collision checking."""

from tentacle.env import jitcache

jitcache.refresh()  # before the jitted modules are imported: their cache is keyed on all of them

from tentacle.env.carving import CarvedLink, CarvedLinks, carve_links, load_carved_links
from tentacle.env.clearance import path_clearance
from tentacle.env.collision import CheckerStats, CollisionChecker, NaiveChecker, motion_fractions
from tentacle.env.errors import SceneError
from tentacle.env.families import FAMILIES, READY_START, generate, verify_scene
from tentacle.env.family_params import GenerationError
from tentacle.env.paths import PathCheck, check_path, edges_certified, path_is_free
from tentacle.env.links import LINK_NAMES, SELF_PAIRS, link_transforms
from tentacle.env.render import render_scene
from tentacle.env.scene import Box, Capsule, Cylinder, Mesh, Scene, Sphere, Target
from tentacle.env.witness import check_witnesses, find_witness

__all__ = [
    "FAMILIES", "LINK_NAMES", "READY_START", "GenerationError", "SELF_PAIRS", "Box", "Capsule", "CarvedLink", "CarvedLinks",
    "CheckerStats", "CollisionChecker", "Cylinder", "Mesh", "NaiveChecker", "Scene",
    "SceneError", "Sphere", "Target", "carve_links", "check_witnesses", "find_witness", "generate", "link_transforms",
    "load_carved_links", "motion_fractions", "PathCheck", "check_path", "edges_certified",
    "path_clearance", "path_is_free", "render_scene", "verify_scene",
]
