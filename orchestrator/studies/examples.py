"""The shipped example systems composed from our FMUs (``ssp/examples/``), written by code.

``truck_crossing_system()`` is the headline case of benchmarks/bench_headline.py: one Truck18
(table 3 of the paper) at 90 km/h crossing the 5-span bridge, on a class-C road with 100 m of
approach before the deck and 30 m after it, every FMU fully coupled at 1 ms (Traffic ->
Truck18 <-> Road, Bridge; ``orchestrator.studies.systems.convoy_system``). Run it with

    vbi run ssp/examples/truck_crossing.ssd

``write_examples()`` writes the shipped files (``python -m orchestrator.studies.examples``);
tests/unit/test_examples.py checks that the shipped ones are what this code writes.
"""

from __future__ import annotations

from pathlib import Path

from orchestrator.compose import SystemBuilder
from orchestrator.paths import SSP_DIR
from orchestrator.studies.catalogue import FIVE_SPANS, ssv
from orchestrator.studies.systems import Vehicle, convoy_system

EXAMPLES_DIR = SSP_DIR / "examples"
#: the road of the example: class C of the paper's table (n0 = 1/(2 pi)), phases of seed 7
ROAD_CLASS_C = {"roughness_mode": 3, "class_given": 3, "seed": 7}
SPEED = 25.0  # m/s (90 km/h)
APPROACH = 100.0  # m of road before the deck (the truck starts there)
RUN_OUT = 30.0  # m of road after the deck (where the traffic zone ends)


def truck_crossing_system() -> SystemBuilder:
    """One Truck18 crossing the 5-span bridge on a class-C road, fully coupled at 1 ms; the
    run ends as the front axle leaves the zone (approach + deck + run-out at 25 m/s)."""
    truck = Vehicle("truck18", ssv("truck18"), speed=SPEED, x0=-APPROACH)
    stop = (APPROACH + sum(FIVE_SPANS) + RUN_OUT) / SPEED
    return convoy_system(
        "truck_crossing",
        [truck],
        stop=stop,
        step=1e-3,
        road_parameters=dict(ROAD_CLASS_C),
        bridge_parameters=ssv("bridge_5span"),
    )


def write_examples(folder: Path = EXAMPLES_DIR) -> list[Path]:
    """Write the composed example SSDs (and their FMU variants registry) into ``folder``."""
    return [truck_crossing_system().write(folder / "truck_crossing.ssd")]


if __name__ == "__main__":  # python -m orchestrator.studies.examples: write the shipped files again
    for written in write_examples():
        print(written)
