"""``tentacle warmup``: every kernel of the commands compiled (or loaded) ahead, said on stdout."""

from __future__ import annotations

from tentacle.cli import main
from tentacle.core import jitcache


def test_warmup_loads_or_compiles_every_group_and_says_where(capsys):
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 5, out
    assert out[0].startswith("IK kernels: ") and out[1].startswith("collision kernels, ")
    assert out[2].startswith("mesh and sight-line kernels: ")
    assert out[3].startswith("carved links and their covers: ")
    for line in out[:4]:
        assert "loaded from the cache in" in line or "compiled" in line
    assert out[4].startswith("warm-up done in") and "numba cache in" in out[4]
    # a second warm-up in the same process compiles nothing: everything it uses is loaded
    before = jitcache.compile_count()
    assert main(["warmup"]) == 0
    assert jitcache.compile_count() == before
    assert capsys.readouterr().out.count("loaded from the cache") == 4
