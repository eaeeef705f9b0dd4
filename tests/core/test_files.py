"""core.files: atomic writes leave the old file or the new one, never a part, never a temp."""

from __future__ import annotations

import os

import pytest

from tentacle.core.files import atomic_open, atomic_path, write_bytes_atomic, write_text_atomic


def test_text_and_bytes(tmp_path):
    write_text_atomic(tmp_path / "a.txt", "héllo\n")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "héllo\n"
    write_bytes_atomic(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    write_text_atomic(tmp_path / "a.txt", "new")
    assert (tmp_path / "a.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.bin"]


def test_mode_follows_the_umask_like_a_plain_write(tmp_path):
    (tmp_path / "plain").write_text("x")
    write_text_atomic(tmp_path / "atomic", "x")
    assert os.stat(tmp_path / "atomic").st_mode == os.stat(tmp_path / "plain").st_mode


class Boom(Exception):
    pass


def test_a_failing_stream_writer_leaves_no_file(tmp_path):
    with pytest.raises(Boom):
        with atomic_open(tmp_path / "c.yaml") as f:
            f.write("half")
            raise Boom
    assert list(tmp_path.iterdir()) == []


def test_a_failing_writer_keeps_the_old_file(tmp_path):
    target = tmp_path / "d.txt"
    target.write_text("old")
    with pytest.raises(Boom):
        with atomic_open(target) as f:
            f.write("new, half")
            raise Boom
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["d.txt"]


def test_atomic_path_keeps_the_suffix_for_savefig(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    with atomic_path(tmp_path / "e.png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        fig.savefig(tmp)
    plt.close(fig)
    assert (tmp_path / "e.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["e.png"]


def test_a_failing_savefig_leaves_no_file(tmp_path):
    with pytest.raises(Boom):
        with atomic_path(tmp_path / "f.png") as tmp:
            tmp.write_bytes(b"partial")
            raise Boom
    assert list(tmp_path.iterdir()) == []


def test_bad_mode():
    with pytest.raises(ValueError, match="mode must be"):
        with atomic_open("x", "a"):
            pass


class Bad(ValueError):
    pass


def test_read_text_and_yaml_name_the_file(tmp_path):
    from tentacle.core.files import read_text, read_yaml

    f = tmp_path / "c.yaml"
    f.write_text("a: [1, 2]\n")
    assert read_yaml(f, Bad, "the config") == ("a: [1, 2]\n", {"a": [1, 2]})
    with pytest.raises(Bad, match=r"none\.yaml: cannot read the config: No such file"):
        read_text(tmp_path / "none.yaml", Bad, "the config")
    f.write_text("a: [1, 2\n")
    with pytest.raises(Bad, match=r"c\.yaml: not valid YAML"):
        read_yaml(f, Bad)
    f.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(Bad, match="not a text file"):
        read_text(f, Bad)
