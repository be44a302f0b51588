"""Generated bad input (issue 16 targets), a sample in `make test` (`mapg bench fuzz` runs the full counts):
0 crashes (tracebacks, exit 3, unexpected exceptions) and 0 exit-0 answers with a sign flipped or a distance
clipped, over bad commands, damaged logs, bad configs and odd CLI arguments to every command."""

from __future__ import annotations

from mapg_robot.bench import fuzz
from mapg_robot.cli.fuzz_cli import cli_cases, run_cli


def _clean(o: fuzz.Outcome, allowed: set[str]) -> None:
    assert o.counts["crash"] == 0 and o.counts["wrong"] == 0, o.bugs
    assert set(o.counts) <= allowed, o.counts


def test_bad_commands_are_parsed_or_refused_in_one_sentence():
    o = fuzz.run_commands(fuzz.bad_commands(300, seed=1))
    _clean(o, {"ok", "refused"})
    assert o.counts["refused"] > 100  # the generator does produce bad numbers and junk


def test_damaged_logs_are_salvaged_or_refused(tmp_path, small_log):
    path, _ = small_log
    o = fuzz.run_logs(path, 40, tmp_path / "logs", seed=2)
    _clean(o, {"ok", "salvaged", "refused"})
    assert o.counts["salvaged"] + o.counts["refused"] >= 30


def test_bad_configs_are_refused_in_one_sentence(tmp_path):
    o = fuzz.run_configs(fuzz.bad_configs(100, seed=3), tmp_path)
    _clean(o, {"ok", "refused"})
    assert o.counts["refused"] >= 70


def test_odd_arguments_to_every_command_give_an_exit_code_not_a_traceback(tmp_path):
    cases = cli_cases(tmp_path)
    assert len({tuple(c[:2]) for c in cases}) > 25  # every command family is in it
    o = run_cli(cases, tmp_path / "cwd")
    _clean(o, {"ok", "refused"})
