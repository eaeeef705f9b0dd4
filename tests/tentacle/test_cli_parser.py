"""The command line registers only the sub-command it runs (start-up), and all of them for
help and unknown commands."""

import json
import subprocess
import sys

from tentacle.cli import COMMANDS, _command_of, build_parser


def test_the_named_command_is_found_after_global_options():
    assert _command_of(["plan", "s.yaml"]) == "plan"
    assert _command_of(["-v", "tour", "s.yaml"]) == "tour"
    assert _command_of(["--help"]) is None
    assert _command_of(["nonsense"]) is None
    assert _command_of([]) is None


def test_a_single_command_parser_parses_like_the_full_one():
    argv = ["plan", "scene.yaml", "--target", "t0", "--time", "0.5"]
    full = vars(build_parser().parse_args(argv))
    one = vars(build_parser("plan").parse_args(argv))
    assert {k: v for k, v in full.items() if k != "func"} == \
        {k: v for k, v in one.items() if k != "func"}
    assert full["func"] is one["func"]


def test_planning_does_not_import_the_other_commands():
    code = ("import sys\nfrom tentacle.cli import main\nmain(['plan', '--help'])\n"
            "import json\nprint(json.dumps(sorted(m for m in sys.modules if m.startswith("
            "('benchmarks', 'tentacle.commands.')))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    loaded = json.loads(out)
    assert not any(m.startswith("benchmarks") for m in loaded)
    assert "tentacle.commands.plan" in loaded
    assert "tentacle.commands.bench" not in loaded and len(COMMANDS) > 5


def test_top_level_help_still_lists_every_command(capsys):
    from tentacle.cli import main

    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in COMMANDS)
