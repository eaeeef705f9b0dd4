"""The batch benchmark's YAML configuration: what to run, parsed and checked once (issue 6, section 1).

Every error names the offending key (``planners[1].params``), so a typo in a long
config fails before any run starts.

Schema (every key but ``scenes``, ``planners`` and ``strategies`` is optional)::

    name: smoke                      # experiment name; logs are "<name>-<family>"
    seed: 1                          # master seed; each run derives its own from it
    time_limit_s: 0.5                # OMPL solve budget per run, seconds
    repeats: 1                       # runs per (scene, target, planner, strategy)
    targets: all                     # all | first | N (the first N) | [names]
    model: capsules                  # collision model of the checker
    scenes:
      families: [shelf, pipes]       # env.FAMILIES
      seeds: [0, 1]                  # a list, or {start: 0, count: 20}
      params: {clutter: {n_objects: 20}}   # family parameters of env.generate
      files: [my_scene.yaml]         # scene files, relative to the config file
    planners:                        # a name, or {name:, params: {...}} (OMPL parameters)
      - RRTConnect
      - {name: BITstar, params: {rewire_factor: 1.1}}
    strategies: all                  # all | [nearest, all-ranges, ...]
    settings: {stop_at_first_solution: true}   # planner.PlanSettings fields
    clearance_samples: 12            # path states whose clearance is measured per run
    timeout: {factor: 4.0, slack_s: 30.0}      # kill a run after factor*limit + slack
    experiment_per: family           # family | config: one OMPL log per family or one
    output: bench-smoke              # output directory (relative to the working directory)
    scene_cache: results/scenes      # generated scenes' folder (default OUTPUT/scenes),
                                     # relative to the working directory; shared by outputs
    archive: false                   # true: runs.csv.gz instead of runs.csv (what
                                     # benchmarks/results keeps; --report-only reads either)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tentacle.ik.errors import TentacleError


class ConfigError(TentacleError, ValueError):
    """A benchmark config that cannot be run; the message names the key."""


class BenchError(TentacleError, RuntimeError):
    """A batch that cannot go on as asked: an unreachable scheduler, an output folder
    holding another configuration's runs, nothing to report. The message says which."""


#: Keys a config may have at the top level.
# Runs per (scene, target, planner, strategy): far above any study, low enough that a typo
# (1e8) is refused instead of expanding a hundred million runs.
MAX_REPEATS = 10_000

TOP_KEYS = ("name", "seed", "time_limit_s", "repeats", "targets", "model", "scenes",
            "planners", "strategies", "settings", "clearance_samples", "timeout",
            "experiment_per", "output", "scene_cache", "archive")
SCENE_KEYS = ("families", "seeds", "params", "files")


@dataclass(frozen=True)
class SceneSpec:
    """One scene of the batch: a generated family member or a scene file.

    Attributes
    ----------
    family : str
        The scene family (``"file"`` for scene files).
    seed : int
        Generator seed (-1 for files).
    params : tuple of (name, value)
        Family parameters given to ``env.generate``.
    file : str or None
        Absolute path of a scene file.
    """

    family: str
    seed: int = -1
    params: tuple = ()
    file: str | None = None

    @property
    def key(self) -> str:
        """A stable name of the scene inside the batch."""
        if self.file is not None:
            return f"file:{Path(self.file).stem}"
        p = ",".join(f"{k}={v}" for k, v in self.params)
        return f"{self.family}-{self.seed:02d}" + (f"[{p}]" if p else "")


@dataclass(frozen=True)
class PlannerEntry:
    """A planner of the batch and its OMPL parameters (sorted (name, value) pairs)."""

    name: str
    params: tuple = ()


@dataclass(frozen=True)
class BenchConfig:
    """A parsed benchmark config; see the module docstring for the YAML keys.

    Attributes
    ----------
    name : str
    seed : int
    time_limit_s : float, seconds
    repeats : int
    targets : "all", "first", int or tuple of str
    model : str
    scenes : tuple of SceneSpec
    planners : tuple of PlannerEntry
    strategies : tuple of str
    settings : tuple of (name, value), planner.PlanSettings overrides
    clearance_samples : int
    timeout_factor : float
    timeout_slack_s : float, seconds
    experiment_per : "family" or "config"
    output : str or None
    scene_cache : str or None
        Folder of the generated scenes; None for ``OUT/scenes``.
    archive : bool
        Write ``runs.csv.gz`` instead of ``runs.csv``.
    source : str
        Where the config came from (file path), for messages.
    text : str
        The config as written (goes into the OMPL log's setup block).
    """

    name: str
    scenes: tuple
    planners: tuple
    strategies: tuple
    seed: int = 0
    time_limit_s: float = 1.0
    repeats: int = 1
    targets: Any = "all"
    model: str = "capsules"
    settings: tuple = ()
    clearance_samples: int = 12
    timeout_factor: float = 4.0
    timeout_slack_s: float = 30.0
    experiment_per: str = "family"
    output: str | None = None
    scene_cache: str | None = None
    archive: bool = False
    source: str = "<dict>"
    text: str = field(default="", repr=False)

    @property
    def hard_timeout_s(self) -> float:
        """Wall time after which a run is killed and recorded as a failure (seconds)."""
        return self.timeout_factor * self.time_limit_s + self.timeout_slack_s

    def scene_dir(self, out_dir) -> Path:
        """Where the generated scenes of the batch are cached."""
        return Path(self.scene_cache) if self.scene_cache else Path(out_dir) / "scenes"

    def experiment_of(self, scene: SceneSpec) -> str:
        """The OMPL experiment a scene's runs belong to."""
        return self.name if self.experiment_per == "config" else f"{self.name}-{scene.family}"


def load_config(path) -> BenchConfig:
    """Read and check a YAML benchmark config.

    Raises
    ------
    ConfigError
        Naming the key at fault; also for a missing file or malformed YAML.
    """
    from tentacle.core.files import read_yaml

    path = Path(path)
    text, data = read_yaml(path, ConfigError, "the config")
    return parse_config(data, source=str(path), base_dir=path.parent, text=text)


def parse_config(data, source: str = "<dict>", base_dir=".", text: str | None = None) -> BenchConfig:
    """Check a config mapping (as ``yaml.safe_load`` gives it) and build a ``BenchConfig``."""
    from tentacle import env

    def err(key: str, msg: str) -> ConfigError:
        return ConfigError(f"{source}: {key}: {msg}")

    _check_keys(data, source, err)
    # checked in the order of the documented keys, so the first fault is the one reported
    name = data.get("name", Path(source).stem if source != "<dict>" else "bench")
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        raise err("name", f"must be a non-empty string without spaces, got {name!r}")
    seed = _int(data.get("seed", 0), "seed", err, minimum=0)
    time_limit_s = _positive(data.get("time_limit_s", 1.0), "time_limit_s", err)
    repeats = _int(data.get("repeats", 1), "repeats", err, minimum=1, maximum=MAX_REPEATS)
    clearance_samples = _int(data.get("clearance_samples", 12), "clearance_samples", err, minimum=0)
    model = data.get("model", "capsules")
    if model not in env.collision.MODELS:
        raise err("model", f"unknown collision model {model!r}; expected one of {env.collision.MODELS}")
    targets = _targets(data.get("targets", "all"), err)
    scenes = _scenes(data["scenes"], err, Path(base_dir), env.FAMILIES)
    planners = _planners(data["planners"], err)
    strategies = _strategies(data["strategies"], err)
    settings = _settings(data.get("settings") or {}, err)
    factor, slack = _timeout(data.get("timeout") or {}, err)
    return BenchConfig(
        name=name, scenes=scenes, planners=planners, strategies=strategies, seed=seed,
        time_limit_s=time_limit_s, repeats=repeats, targets=targets, model=model,
        settings=tuple(sorted(settings.items())), clearance_samples=clearance_samples,
        timeout_factor=factor, timeout_slack_s=slack,
        experiment_per=_experiment_per(data.get("experiment_per", "family"), err),
        output=_output(data.get("output"), err),
        scene_cache=_output(data.get("scene_cache"), err, "scene_cache"),
        archive=_bool(data.get("archive", False), "archive", err), source=source,
        text=text if text is not None else yaml.safe_dump(data),
    )


def _check_keys(data, source: str, err) -> None:
    """A mapping of known keys with the required ones present."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: the config must be a mapping of keys, got {type(data).__name__}")
    for k in data:
        if k not in TOP_KEYS:
            raise err(str(k), f"unknown key; expected one of {list(TOP_KEYS)}")
    for k in ("scenes", "planners", "strategies"):
        if k not in data:
            raise err(k, "missing (required)")


def _targets(targets, err):
    """``all``, ``first``, a count, or a tuple of target names."""
    if isinstance(targets, bool):
        raise err("targets", f"must be all, first, a count or a list of names, got {targets!r}")
    if isinstance(targets, int):
        if targets < 1:
            raise err("targets", f"a count must be at least 1, got {targets}")
        return targets
    if isinstance(targets, list):
        if not targets or not all(isinstance(t, str) for t in targets):
            raise err("targets", f"a list must hold target names, got {targets!r}")
        return tuple(targets)
    if targets not in ("all", "first"):
        raise err("targets", f"must be all, first, a count or a list of names, got {targets!r}")
    return targets


def _planners(raw, err) -> tuple:
    """The planner entries, each a name with its OMPL parameters."""
    if not isinstance(raw, list) or not raw:
        raise err("planners", "must be a non-empty list of planner names or {name:, params:}")
    planners: list[PlannerEntry] = []
    for i, p in enumerate(raw):
        entry = _planner(p, f"planners[{i}]", err)
        if entry in planners:
            raise err(f"planners[{i}]", f"planner {entry.name} with these parameters is listed twice")
        planners.append(entry)
    return tuple(planners)


def _planner(p, key: str, err) -> PlannerEntry:
    from tentacle import planner

    if isinstance(p, str):
        p = {"name": p}
    if not isinstance(p, dict):
        raise err(key, f"must be a planner name or a mapping, got {p!r}")
    for k in p:
        if k not in ("name", "params"):
            raise err(f"{key}.{k}", "unknown key; expected name or params")
    pname = p.get("name")
    if pname not in planner.PLANNERS:
        raise err(f"{key}.name", f"unknown planner {pname!r}; choose one of {planner.planner_names()}")
    params = p.get("params") or {}
    if not isinstance(params, dict) or not all(isinstance(k, str) for k in params):
        raise err(f"{key}.params", f"must be a mapping of OMPL parameter names, got {params!r}")
    for k, v in params.items():
        if not isinstance(v, (int, float, str, bool)):
            raise err(f"{key}.params.{k}", f"must be a number, boolean or string, got {v!r}")
    return PlannerEntry(pname, tuple(sorted(params.items())))


def _strategies(strategies, err) -> tuple:
    from tentacle import planner

    if strategies == "all":
        strategies = list(planner.STRATEGIES)
    if not isinstance(strategies, list) or not strategies:
        raise err("strategies", f"must be all or a non-empty list of {list(planner.STRATEGIES)}")
    for i, s in enumerate(strategies):
        if s not in planner.STRATEGIES:
            raise err(f"strategies[{i}]", f"unknown strategy {s!r}; choose one of {list(planner.STRATEGIES)}")
    if len(set(strategies)) != len(strategies):
        raise err("strategies", "a strategy is listed twice")
    return tuple(strategies)


def _settings(settings, err) -> dict:
    """``planner.PlanSettings`` fields (not the time limit, not OMPL parameters)."""
    from tentacle import planner

    if not isinstance(settings, dict):
        raise err("settings", f"must be a mapping of planner.PlanSettings fields, got {settings!r}")
    fields = {f.name for f in dataclasses.fields(planner.PlanSettings)}
    for k in settings:
        if k not in fields:
            raise err(f"settings.{k}", f"not a PlanSettings field; expected one of {sorted(fields)}"
                      + (" (use the top-level time_limit_s)" if k == "time_limit_s" else ""))
        if k == "planner_params":
            raise err(f"settings.{k}", "give OMPL parameters per planner: planners[i].params")
    try:
        planner.PlanSettings(**settings)
    except (TypeError, ValueError) as exc:
        raise err("settings", str(exc)) from None
    return settings


def _timeout(timeout, err) -> tuple[float, float]:
    """(factor, slack_s) of the per-run timeout."""
    if not isinstance(timeout, dict):
        raise err("timeout", f"must be a mapping {{factor:, slack_s:}}, got {timeout!r}")
    for k in timeout:
        if k not in ("factor", "slack_s"):
            raise err(f"timeout.{k}", "unknown key; expected factor or slack_s")
    factor = _positive(timeout.get("factor", 4.0), "timeout.factor", err)
    if factor < 1.0:
        raise err("timeout.factor", f"must be at least 1 (a multiple of time_limit_s), got {factor}")
    return factor, _positive(timeout.get("slack_s", 30.0), "timeout.slack_s", err)


def _experiment_per(value, err) -> str:
    if value not in ("family", "config"):
        raise err("experiment_per", f"must be family or config, got {value!r}")
    return value


def _output(output, err, key="output"):
    if output is not None and (not isinstance(output, str) or not output):
        raise err(key, f"must be a directory path, got {output!r}")
    return output


def _bool(v, key, err) -> bool:
    if not isinstance(v, bool):
        raise err(key, f"must be true or false, got {v!r}")
    return v


def _int(v, key, err, minimum=None, maximum=None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise err(key, f"must be an integer, got {v!r}")
    if minimum is not None and v < minimum:
        raise err(key, f"must be at least {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise err(key, f"must be at most {maximum}, got {v}")
    return int(v)


def _positive(v, key, err) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or v != v or v == float("inf"):
        raise err(key, f"must be a positive number, got {v!r}")
    return float(v)


def _scenes(raw, err, base_dir: Path, families_known) -> tuple:
    if not isinstance(raw, dict):
        raise err("scenes", "must be a mapping with families/seeds/params and/or files")
    for k in raw:
        if k not in SCENE_KEYS:
            raise err(f"scenes.{k}", f"unknown key; expected one of {list(SCENE_KEYS)}")
    out: list[SceneSpec] = []
    families = raw.get("families") or []
    if families == "all":
        families = list(families_known)
    if not isinstance(families, list):
        raise err("scenes.families", f"must be all or a list of {list(families_known)}")
    for i, f in enumerate(families):
        if f not in families_known:
            raise err(f"scenes.families[{i}]", f"unknown family {f!r}; expected one of {list(families_known)}")
    seeds = raw.get("seeds", [0])
    if isinstance(seeds, dict):
        for k in seeds:
            if k not in ("start", "count"):
                raise err(f"scenes.seeds.{k}", "unknown key; expected start or count")
        start = _int(seeds.get("start", 0), "scenes.seeds.start", err, minimum=0)
        count = _int(seeds.get("count", 1), "scenes.seeds.count", err, minimum=1)
        seeds = list(range(start, start + count))
    if not isinstance(seeds, list) or not seeds:
        raise err("scenes.seeds", f"must be a list of integers or {{start:, count:}}, got {seeds!r}")
    for i, s in enumerate(seeds):
        _int(s, f"scenes.seeds[{i}]", err, minimum=0)
    params = raw.get("params") or {}
    if not isinstance(params, dict):
        raise err("scenes.params", "must map family names to parameter mappings")
    for f, p in params.items():
        if f not in families:
            raise err(f"scenes.params.{f}", f"not one of the listed families {families}")
        if not isinstance(p, dict):
            raise err(f"scenes.params.{f}", f"must be a mapping of parameters, got {p!r}")
    for f in families:
        p = tuple(sorted((params.get(f) or {}).items()))
        out.extend(SceneSpec(f, int(s), p) for s in seeds)
    files = raw.get("files") or []
    if not isinstance(files, list):
        raise err("scenes.files", "must be a list of scene file paths")
    for i, fp in enumerate(files):
        path = (base_dir / str(fp)).resolve()
        if not path.is_file():
            raise err(f"scenes.files[{i}]", f"no such scene file {str(path)!r}")
        out.append(SceneSpec("file", -1, (), str(path)))
    if not out:
        raise err("scenes", "names no scene (give families or files)")
    return tuple(out)
