"""``tentacle bench CONFIG.yaml``: batch planning benchmarks in OMPL's log format (issue 6)."""

from __future__ import annotations


def register(sub) -> None:
    from tentacle.benchmarks.batch.command import DESCRIPTION, add_arguments

    p = sub.add_parser("bench", help="run a batch planning benchmark from a YAML config",
                       description=DESCRIPTION)
    add_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from tentacle.benchmarks.batch.command import run

    return run(args)
