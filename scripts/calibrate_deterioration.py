"""Calibrate the road deterioration model to the paper's table 2 and write its parameter sets.

    python scripts/calibrate_deterioration.py            # prints, writes the SSV files
    python scripts/calibrate_deterioration.py --dry-run  # prints only

The calibration is fmus/road/calibrate_deterioration.py (docs/road.md gives the method); this
script prints each fit (constants, margins, years 1-20), the identifiability of eta for other
assumed IRI0, and writes ssp/params/road_deterioration.ssv (the paper's form of eq. 24) and
road_deterioration_hdm.ssv (the HDM form).
"""

from __future__ import annotations

import argparse
import sys

from fmus.road.calibrate_deterioration import (
    TABLE2,
    calibrate,
    feasible_eta_range,
    report,
    sequence,
    ssv_params,
)
from fmus.road.deterioration import FORMS
from fmus.road.psd import CLASS_LETTERS
from orchestrator.ssp import write_ssv
from orchestrator.studies.catalogue import PARAMS_DIR


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dry-run", action="store_true", help="print, do not write SSV files")
    args = parser.parse_args(argv)

    fits = {form: calibrate(form) for form in FORMS}
    for form, fit in fits.items():
        print(report(fit))
        seq = sequence(fit.model(), 0.0, range(1, 16))
        got = {t: CLASS_LETTERS.index(c.rstrip("+")) + 1 for t, _, _, c in seq}
        if got != TABLE2 or fit.margin <= 0:
            print(f"  form {form}: table 2 NOT reproduced within the bounds", file=sys.stderr)
    print("\nIdentifiability: feasible eta range (best margin, m/km) for other assumed IRI0:")
    for form in FORMS:
        for iri0 in (0.6, 0.8, 1.0, 1.2, 1.4, 1.6):
            fr = feasible_eta_range(form, iri0)
            text = "infeasible" if fr is None else f"eta {fr[0]:.4f}-{fr[1]:.4f}, {fr[2]:.4f}"
            print(f"  {form:5s} IRI0 = {iri0:.1f}: {text}")

    if not args.dry_run:
        types = {"deterioration_form": "Integer"}
        write_ssv(
            ssv_params(fits["paper"]),
            PARAMS_DIR / "road_deterioration.ssv",
            name="road_deterioration",
            types=types,
        )
        write_ssv(
            ssv_params(fits["hdm"]),
            PARAMS_DIR / "road_deterioration_hdm.ssv",
            name="road_deterioration_hdm",
            types=types,
        )
        print(f"\nwrote {PARAMS_DIR / 'road_deterioration.ssv'} and road_deterioration_hdm.ssv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
