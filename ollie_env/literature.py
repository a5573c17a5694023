"""Literature ground-reaction-force bands for the ollie, shipped as package data.

Source: ``data/grf_literature.csv``, values read off Fig. 8 of Anderson, Shield
& Patel, "The Ollie: A Case Study in Trajectory Optimization with Varied
Contacts", which draws them from Frederick, Determan & Whittlesey 2006 (J Appl
Biomech 22:33-40) and related force-plate studies. Peak vertical GRF of both
wheels together, in rider body weights.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

DATA_FILE = Path(__file__).parent / "data" / "grf_literature.csv"


@dataclass(frozen=True)
class GrfBand:
    manoeuvre: str
    phase: str  # "takeoff" or "landing"
    lower: float  # BW
    mean: float
    upper: float
    paper_sim: float  # the paper's own simulated peak

    def contains(self, value: float) -> bool:
        return self.lower <= value <= self.upper


@lru_cache(maxsize=1)
def grf_bands() -> dict[tuple[str, str], GrfBand]:
    """Bands keyed by (manoeuvre, phase)."""
    rows = [line for line in DATA_FILE.read_text().splitlines() if not line.startswith("#")]
    bands = {}
    for row in csv.DictReader(rows):
        band = GrfBand(
            row["manoeuvre"],
            row["phase"],
            float(row["lower"]),
            float(row["mean"]),
            float(row["upper"]),
            float(row["paper_sim"]),
        )
        bands[(band.manoeuvre, band.phase)] = band
    return bands


def citation() -> str:
    """The source lines of the data file."""
    return "\n".join(
        line[2:] for line in DATA_FILE.read_text().splitlines() if line.startswith("#")
    )
