"""``--help`` of every command: option help shown as written, flags without a value placeholder."""

from __future__ import annotations

import re

import pytest
import typer.main
from typer.testing import CliRunner

from rotequil_logs.cli import app

runner = CliRunner()


def _commands() -> dict[str, list[tuple[str, str, bool]]]:
    group = typer.main.get_command(app)
    out: dict[str, list[tuple[str, str, bool]]] = {}
    for name, cmd in group.commands.items():  # type: ignore[attr-defined]
        out[name] = [
            (p.opts[0], getattr(p, "help", None) or "", bool(getattr(p, "is_flag", False)))
            for p in cmd.params
        ]
    return out


COMMANDS = _commands()


def test_the_commands_a_user_needs_are_registered() -> None:
    assert {
        "info",
        "ingest",
        "calibrate",
        "model",
        "simulate",
        "simulate-campaign",
        "run",
        "report",
        "demo",
    } <= set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_keeps_bracketed_text_and_shows_no_bool_placeholder(command: str) -> None:
    result = runner.invoke(app, [command, "--help"], env={"COLUMNS": "100"})
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())  # wrapping may split a bracket across lines
    assert "<bool>" not in text
    bracketed = [b for _, h, _ in COMMANDS[command] for b in re.findall(r"\[[^\]]+\]", h)]
    for b in bracketed:
        assert " ".join(b.split()) in text, f"{command} --help lost {b!r}"
    for opt, _, is_flag in COMMANDS[command]:
        if is_flag and opt.startswith("--"):
            line = next(ln for ln in result.output.splitlines() if ln.strip().startswith(opt))
            assert re.match(rf"\s*{re.escape(opt)}(\s{{2,}}|,|\s/\s--|$)", line), line  # no placeholder


def test_known_brackets_survive() -> None:
    model = " ".join(runner.invoke(app, ["model", "--help"], env={"COLUMNS": "100"}).output.split())
    assert "[paper: 0.7]" in model and "[system]" in model and "[default: 0.0]" in model
