"""Build mutant cases from the seeds, run them, minimise the crashes."""

from __future__ import annotations

import hashlib
import random
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .harness import crashes, run_cases
from .mutate import mutate
from .seeds import csv_seeds, log_seeds

REGRESSIONS = Path(__file__).resolve().parents[1] / "data" / "regressions"


@dataclass(frozen=True)
class Case:
    """One mutant: where it is, which file in it was mutated, and how it was made."""

    id: str
    kind: str  # "log" or "csv"
    fmt: str
    path: Path  # the file or bag directory handed to the reader
    target: Path  # the mutated file (== path for single files)
    recipe: str

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "kind": self.kind, "path": str(self.path)}


def _digest(p: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p.rglob("*")) if p.is_dir() else [p]:
        if f.is_file():
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def build_cases(workdir: Path, *, per_format: int, seed: int, max_seed_bytes: int | None) -> list[Case]:
    """``per_format`` mutants for every registered reader's format and for the bench CSV reader."""
    rng = random.Random(seed)
    cases: list[Case] = []
    groups: dict[str, list[Path]] = dict(log_seeds(max_bytes=max_seed_bytes))
    groups["csv"] = csv_seeds()
    for fmt, seeds in sorted(groups.items()):
        if not seeds:
            continue
        blobs: dict[Path, bytes] = {}
        for k in range(per_format):
            src = seeds[k % len(seeds)]
            cid = f"{fmt}-{seed}-{k}"
            dst = workdir / cid
            if src.is_dir():  # a ROS 2 bag: mutate one of its files
                shutil.copytree(src, dst)
                files = sorted(f for f in dst.iterdir() if f.is_file())
                target = next((f for f in files if f.suffix in (".db3", ".mcap")), files[0])
                if rng.random() < 0.25:
                    target = dst / "metadata.yaml"
                path = dst
            else:
                dst.mkdir()
                target = path = dst / src.name
                shutil.copyfile(src, target)
            data = target.read_bytes()
            other = blobs.setdefault(src, data) if not src.is_dir() else data
            kind = "csv" if fmt == "csv" else "log"
            ffmt = (
                "csv" if target.suffix in (".yaml", ".csv") else ("mcap" if target.suffix == ".mcap" else fmt)
            )
            mutant, recipe = mutate(data, ffmt, rng, splice_from=other)
            target.write_bytes(mutant)
            cases.append(Case(cid, kind, fmt, path, target, f"{src.name}: {recipe}"))
    return cases


def run_campaign(
    workdir: Path, *, per_format: int, seed: int, max_seed_bytes: int | None, workers: int = 2
) -> tuple[list[Case], list[dict[str, Any]], list[str]]:
    """Build and run a campaign; returns the cases, their results and the ids whose source changed."""
    cases = build_cases(workdir, per_format=per_format, seed=seed, max_seed_bytes=max_seed_bytes)
    before = {c.id: _digest(c.path) for c in cases}
    results = run_cases([c.as_dict() for c in cases], workers=workers)
    changed = [c.id for c in cases if _digest(c.path) != before[c.id]]
    return cases, results, changed


def _signature(r: dict[str, Any]) -> tuple[str, str]:
    return (str(r.get("type")), str(r.get("where")))


def minimise(case: Case, result: dict[str, Any], workdir: Path, *, rounds: int = 8) -> bytes:
    """The smallest mutant (of the mutated file) found that still crashes the same way (ddmin-like)."""
    want = _signature(result)
    data = case.target.read_bytes()
    chunks = 2
    for round_no in range(rounds):
        if len(data) < 2 or chunks > len(data):
            break
        size = -(-len(data) // chunks)
        trials = []
        for i in range(chunks):
            cand = data[: i * size] + data[(i + 1) * size :]
            tdir = workdir / f"min-{case.id}-{round_no}-{i}"
            if case.path.is_dir():
                shutil.copytree(case.path, tdir)
                (tdir / case.target.name).write_bytes(cand)
                trials.append(({"id": tdir.name, "kind": case.kind, "path": str(tdir)}, cand))
            else:
                tdir.mkdir()
                (tdir / case.target.name).write_bytes(cand)
                trials.append(
                    ({"id": tdir.name, "kind": case.kind, "path": str(tdir / case.target.name)}, cand)
                )
        results = run_cases([t[0] for t in trials], workers=2)
        smaller = next(
            (cand for (_, cand), r in zip(trials, results, strict=True) if _signature(r) == want), None
        )
        if smaller is not None:
            data = smaller
            chunks = max(2, chunks - 1)
        else:
            chunks *= 2
    return data


def save_regression(case: Case, data: bytes, result: dict[str, Any], out: Path = REGRESSIONS) -> Path:
    """Write a minimised crash as ``<format>-<sha8><suffix>`` (a bag as a directory) with a note."""
    out.mkdir(parents=True, exist_ok=True)
    tag = hashlib.sha256(data).hexdigest()[:8]
    if case.path.is_dir():
        dst = out / f"{case.fmt}-{tag}"
        if not dst.exists():
            shutil.copytree(case.path, dst)
            (dst / case.target.name).write_bytes(data)
    else:
        dst = out / f"{case.fmt}-{tag}{case.target.suffix}"
        dst.write_bytes(data)
    note = dst.parent / (dst.name + ".txt")
    note.write_text(
        f"{case.recipe}\n{result.get('type')} at {result.get('where')}: {result.get('message', '')}\n"
    )
    return dst


def crash_report(cases: Sequence[Case], results: Sequence[dict[str, Any]]) -> str:
    by_id = {c.id: c for c in cases}
    return "\n".join(
        f"{r['id']} ({by_id[r['id']].recipe}): {r.get('type')} at {r.get('where')}: {r.get('message', '')}"
        for r in crashes(results)
    )
