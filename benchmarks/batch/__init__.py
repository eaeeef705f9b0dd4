"""Batch planning benchmarks: strategies x planners x scenes, in OMPL's log format (issue 6)."""

from tentacle.benchmarks.batch.config import (
    BenchConfig,
    BenchError,
    ConfigError,
    load_config,
    parse_config,
)
from tentacle.benchmarks.batch.runner import BatchOutcome, RunStore, Sandbox, expand, run_batch
from tentacle.benchmarks.batch.trial import COLUMNS, STATUSES, Run

__all__ = [
    "COLUMNS", "STATUSES", "BatchOutcome", "BenchConfig", "BenchError", "ConfigError", "Run",
    "RunStore", "Sandbox", "expand", "load_config", "parse_config", "run_batch",
]
