"""`mapg convert` command: summary output, default output path, one-sentence errors."""

from __future__ import annotations

import bz2
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from mapg_robot.cli.convert_cmd import convert
from mapg_robot.convert import TruncatedInputError
from mapg_robot.errors import MapgError

from tests.test_convert_carmen import INTEL, TINY


@pytest.fixture
def app() -> typer.Typer:
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    app.command("convert")(convert)
    app.command("noop")(lambda: None)  # two commands, so `convert` stays a sub-command
    return app


def test_convert_prints_summary_and_writes_default_output(app: typer.Typer, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "tiny.clf").write_text(TINY)
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["convert", "tiny.clf", "--rename", "/scan:/scan_front"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "cache/logs/tiny.mcap").is_file()
    for text in ("Converted topics", "/scan_front", "/odom", "malformed ODOM (not a number)", "line 7"):
        assert text in result.output


def test_convert_errors_are_one_sentence(app: typer.Typer, tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(app, ["convert", str(tmp_path / "missing.bag")])
    assert isinstance(result.exception, MapgError) and "does not exist" in str(result.exception)
    (tmp_path / "tiny.clf").write_text(TINY)
    result = runner.invoke(app, ["convert", str(tmp_path / "tiny.clf"), str(tmp_path / "o.mcap"), "--rename", "/scan"])
    assert isinstance(result.exception, MapgError) and "OLD:NEW" in str(result.exception)


@pytest.mark.skipif(not INTEL.exists(), reason="Intel Research Lab log not available")
def test_truncated_input_prints_summary_then_fails(app: typer.Typer, tmp_path: Path) -> None:
    with bz2.open(INTEL, "rb") as fh:
        head = b"".join(line for _, line in zip(range(1500), fh))
    data = bz2.compress(head, compresslevel=1)
    (tmp_path / "cut.clf.bz2").write_bytes(data[: len(data) // 2])
    result = CliRunner().invoke(app, ["convert", str(tmp_path / "cut.clf.bz2"), str(tmp_path / "cut.mcap")])
    assert isinstance(result.exception, TruncatedInputError)
    assert "Converted topics" in result.output and (tmp_path / "cut.mcap").is_file()
