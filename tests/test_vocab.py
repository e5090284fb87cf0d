"""One vocabulary: phase names, modes and format names are defined in rotequil_logs/vocab.py only."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from rotequil_logs.ingest import READERS, get_reader
from rotequil_logs.sim.export import EXPORTERS, MOCAP_FALLBACK, get_exporter
from rotequil_logs.vocab import (
    FORMAT_ALIASES,
    FORMAT_NAMES,
    MODES,
    PHASE_NAMES,
    WRITABLE_FORMATS,
    canonical_format,
)

PACKAGE = Path(__file__).resolve().parents[1] / "rotequil_logs"
FORMAT_WORDS = frozenset(FORMAT_NAMES) | frozenset(FORMAT_ALIASES)


def stray_vocabulary(source: str) -> list[str]:
    """Tuple/list/set literals (also ``Literal[...]``) that spell out a part of the vocabulary.

    A literal holding three or more phase names, both flight modes, or three or more
    format names (or aliases) is a second definition of the vocabulary.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Tuple | ast.List | ast.Set):
            continue
        words = {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
        if len(words & set(PHASE_NAMES)) >= 3 or set(MODES) <= words or len(words & FORMAT_WORDS) >= 3:
            found.append(f"line {node.lineno}: {sorted(words)}")
    return found


def test_the_checker_finds_a_second_definition() -> None:
    assert stray_vocabulary('PHASES = ("ground", "takeoff", "hover")')
    assert stray_vocabulary('Mode = Literal["static", "rotating"]')
    assert stray_vocabulary('FORMATS = ["ulog", "bin", "tlog"]')
    assert not stray_vocabulary('x = ("hover", "landing")\nfmt = "ulog"')


@pytest.mark.parametrize(
    "module",
    sorted(p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py") if p.name != "vocab.py"),
)
def test_no_module_defines_the_vocabulary_again(module: str) -> None:
    assert stray_vocabulary((PACKAGE / module).read_text(encoding="utf-8")) == []


def test_readers_and_writers_use_the_one_spelling() -> None:
    assert set(READERS) <= set(FORMAT_NAMES)
    for name in READERS:
        assert get_reader(name).name == name
    assert tuple(EXPORTERS) == WRITABLE_FORMATS
    assert set(WRITABLE_FORMATS) <= set(READERS)  # everything the simulator writes can be read back
    for name, exporter in EXPORTERS.items():
        assert exporter.name == name
    assert MOCAP_FALLBACK in EXPORTERS


@pytest.mark.parametrize(("alias", "name", "suffix"), [("bin", "dataflash", ".bin"), ("bag", "ros1", ".bag")])
def test_old_spellings_are_aliases(alias: str, name: str, suffix: str) -> None:
    assert canonical_format(alias) == name
    assert get_exporter(alias) is get_exporter(name)
    assert get_exporter(alias).suffix == suffix  # files keep the suffix each format uses
