"""env: inspection scenes, the arm's collision geometry and FCL collision checking."""

from env.carving import CarvedLink, CarvedLinks, carve_links, load_carved_links
from env.collision import CheckerStats, CollisionChecker, NaiveChecker, motion_fractions
from env.errors import SceneError
from env.families import FAMILIES, READY_START, generate, verify_scene
from env.family_params import GenerationError
from env.links import LINK_NAMES, SELF_PAIRS, link_transforms
from env.render import render_scene
from env.scene import Box, Capsule, Cylinder, Mesh, Scene, Sphere, Target
from env.witness import check_witnesses, find_witness

__all__ = [
    "FAMILIES", "LINK_NAMES", "READY_START", "GenerationError", "SELF_PAIRS", "Box", "Capsule", "CarvedLink", "CarvedLinks",
    "CheckerStats", "CollisionChecker", "Cylinder", "Mesh", "NaiveChecker", "Scene",
    "SceneError", "Sphere", "Target", "carve_links", "check_witnesses", "find_witness", "generate", "link_transforms",
    "load_carved_links", "motion_fractions", "render_scene", "verify_scene",
]
