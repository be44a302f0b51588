"""User text is printed as text (issue 16 item 6): paths, commands and labels with rich markup or emoji codes
in them ('[x]', '[/x]', ':smile:') come out verbatim from the commands that echo them, on success too."""

from __future__ import annotations

import shutil

from mapg_robot.cli.fuzz_cli import run_cli
from tests.conftest import REPO

ODD = "[x] [/x] :smile: [bold]b[/]"


def _out(argv: list[str], cwd) -> str:
    import contextlib
    import io
    import sys

    from mapg_robot.cli.main import main

    buf = io.StringIO()
    saved = sys.argv  # the CLI's consoles follow sys.stdout / sys.stderr: redirecting those is enough
    sys.argv = ["mapg", *argv]
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            main()
    except SystemExit as exc:
        assert exc.code in (0, None, 1), buf.getvalue()  # 1: a bad-input sentence (the missing file)
    finally:
        sys.argv = saved
    return buf.getvalue()


def test_odd_paths_and_commands_are_echoed_verbatim(tmp_path):
    d = tmp_path / "a[" / "x] :smile: [bold]b"  # the path holds 'a[/x]', an opening tag and an emoji code
    d.mkdir(parents=True)
    for name in ("default.mcap", "default.gt.json", "default.gt.pgm", "default.gt.yaml"):
        shutil.copy(REPO / "logs" / name, d / name)
    assert f"{d}/default.mcap" in _out(["info", str(d / "default.mcap")], tmp_path)
    assert f"sim gt {d}/default.gt.json" in _out(["ground", "--map", str(d / "default.gt.json"), "go to the bed",
                                                   "--robot-pose", "4,7.5,0"], tmp_path)
    assert f"{d}/s.gt.json" in _out(["sim", "--seed", "3", "--duration", "1", "--out", str(d / "s.mcap")], tmp_path)
    text = f"go to the bed {ODD}"
    assert text in _out(["parse", text], tmp_path)
    missing = d / "nope.tum"
    assert str(missing) in _out(["eval-traj", str(missing), str(d / "default.gt.json")], tmp_path)
    assert run_cli([["info", str(d / "nope.mcap")]], tmp_path).counts["crash"] == 0
