#!/usr/bin/env python3
"""Regenerate brdfgen/data/conductors_rgb.json from the spectral tables in brdfgen/data/conductors/.

Usage (from anywhere; needs numpy, scipy and colour-science)::

    python scripts/reduce_conductors.py            # rewrite the JSON
    python scripts/reduce_conductors.py --check    # exit 1 if the JSON is out of date

The reduction itself (spectral Fresnel -> CIE 1931 2 deg / D65 -> linear sRGB -> per-channel
(eta, k) least-squares fit) is brdfgen.spectral.build_conductor_table; see that module's
docstring.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing brdfgen

from brdfgen import spectral  # noqa: E402

OUT = ROOT / "brdfgen" / "data" / "conductors_rgb.json"
TOLERANCE = 1e-6  # same bound as tests/test_spectral.py


def _numbers(entry: dict) -> list[float]:
    return [*entry["eta"], *entry["k"], entry["max_fit_residual"]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with the existing JSON instead of writing it")
    parser.add_argument("--illuminant", default="D65", help="CIE illuminant name (default D65)")
    args = parser.parse_args(argv)

    table = spectral.build_conductor_table(args.illuminant)
    if args.check:
        old = json.loads(OUT.read_text(encoding="utf-8"))
        stale = [s for s in table if s not in old or max(
            abs(a - b) for a, b in zip(_numbers(table[s]), _numbers(old[s]))) > TOLERANCE]
        stale += [s for s in old if s not in table]
        if stale:
            print(f"{OUT.relative_to(ROOT)} is out of date for: {', '.join(stale)}")
            return 1
        print(f"{OUT.relative_to(ROOT)} is up to date")
        return 0

    OUT.write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    for symbol, e in table.items():
        eta = ", ".join(f"{v:.4f}" for v in e["eta"])
        k = ", ".join(f"{v:.4f}" for v in e["k"])
        print(f"{symbol}: eta = ({eta})  k = ({k})  max residual {e['max_fit_residual']:.1e}")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
