"""What formation partners cost ``run``: every vehicle flight of a pipeline with no, needed or all partners.

Run: ``python benchmarks/bench_partners.py [--repeat 5] [--pipeline pipelines/demo.toml]``.

In one process, after the imports and one untimed pass, every (flight,
vehicle) task of the pipeline is processed with
:func:`rotequil_logs.pipeline.process_flight` three ways, alternated within
each repeat so that all share the machine's noise:

``none``
    no partners (what ``run`` did before partners: its sources only);
``needed``
    the other vehicles' own logs as partners, read only where the
    kinematics uses one (``partners_when="needed"``: what ``run`` does now);
``always``
    the same partners, always read and aligned (what ``ingest`` does).

Twice: on the pipeline as written (the sample campaign has motion capture
of the payload, so ``needed`` reads no partner) and on the same pipeline
with its ``shared`` sources dropped (no motion capture: every task reads
its partner). Prints, per variant, the best of ``--repeat`` of the total
over all tasks (s), per task (ms), and the β sources of the windows, which
say whether the partner changed the kinematics. Not a test: nothing here
asserts on time. Wrap it in ``flock /tmp/bench.lock`` on a shared machine.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

from rotequil_logs.config import SHARED_LOGS, PipelineConfig, load_pipeline
from rotequil_logs.pipeline import FlightResult, campaign_options, campaign_partners, process_flight

REPO = Path(__file__).resolve().parents[1]
POLICIES = ("none", "needed", "always")


def _without_shared(config: PipelineConfig) -> PipelineConfig:
    flights = [
        f.model_copy(update={"logs": {k: v for k, v in f.logs.items() if k != SHARED_LOGS}})
        for f in config.flights
    ]
    return config.model_copy(update={"flights": flights})


def _tasks(config: PipelineConfig, policy: str) -> list[FlightResult]:
    out = []
    for flight in config.flights:
        for vehicle in flight.vehicles:
            partners = [] if policy == "none" else campaign_partners(config, flight.name, vehicle)
            out.append(
                process_flight(
                    flight.sources(vehicle),
                    vehicle=vehicle,
                    calibration=config.vehicle(vehicle).calibration,
                    params=config.params,
                    options=campaign_options(config, flight.name),
                    partners=partners,
                    partners_when="always" if policy == "always" else "needed",
                )
            )
    return out


def main() -> None:
    """Time the three policies on the pipeline and on it without shared sources."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--pipeline", type=Path, default=REPO / "pipelines" / "demo.toml")
    args = ap.parse_args()
    base = load_pipeline(args.pipeline)
    for label, config in (("as written", base), ("shared sources dropped", _without_shared(base))):
        n = sum(len(f.vehicles) for f in config.flights)
        best = dict.fromkeys(POLICIES, float("inf"))
        sources: dict[str, Counter[str]] = {}
        for policy in POLICIES:  # untimed: first-use caches
            _tasks(config, policy)
        for _ in range(args.repeat):
            for policy in POLICIES:
                t0 = time.perf_counter()
                results = _tasks(config, policy)
                best[policy] = min(best[policy], time.perf_counter() - t0)
                sources[policy] = Counter(w.beta_source for r in results for w in r.windows)
        print(f"{args.pipeline.name}, {label}: {n} vehicle flights, best of {args.repeat}")
        for policy in POLICIES:
            extra = best[policy] - best["none"]
            print(
                f"  {policy:<7} {best[policy]:7.3f} s  {1000 * best[policy] / n:6.1f} ms/task  "
                f"{1000 * extra / n:+6.1f} ms/task vs none  beta sources {dict(sorted(sources[policy].items()))}"
            )


if __name__ == "__main__":
    main()
