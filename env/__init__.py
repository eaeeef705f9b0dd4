"""env: inspection scenes, the arm's collision geometry and collision checking (compiled, FCL for meshes)."""

from env.carving import CarvedLink, CarvedLinks, carve_links, load_carved_links
from env.collision import CheckerStats, CollisionChecker, NaiveChecker, motion_fractions
from env.errors import SceneError
from env.families import FAMILIES, generate, verify_scene
from env.links import LINK_NAMES, SELF_PAIRS, link_transforms
from env.render import render_scene
from env.scene import Box, Capsule, Cylinder, Mesh, Scene, Sphere, Target

__all__ = [
    "FAMILIES", "LINK_NAMES", "SELF_PAIRS", "Box", "Capsule", "CarvedLink", "CarvedLinks",
    "CheckerStats", "CollisionChecker", "Cylinder", "Mesh", "NaiveChecker", "Scene",
    "SceneError", "Sphere", "Target", "carve_links", "generate", "link_transforms",
    "load_carved_links", "motion_fractions", "render_scene", "verify_scene",
]
