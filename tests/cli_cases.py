"""Command lines shared by the figure-contract and the table-width tests: small, fast cases
of the dexterity commands (planar, a TDR comparison, spatial)."""

from __future__ import annotations

DEXTERITY_CASES: dict[str, list[str]] = {
    "dexterity planar": [
        "dexterity",
        "planar-7",
        "--target",
        "0,-20mm,40mm",
        "--divisions",
        "2,2,3",
        "--resolution",
        "2",
    ],
    "dexterity compare": [
        "dexterity",
        "planar-6",
        "--target",
        "0,-10mm,30mm",
        "--divisions",
        "2,2,2",
        "--compare",
        "tdr:3,3",
    ],
    "dexterity spatial": [
        "dexterity",
        "spatial-7",
        "--target",
        "20mm,20mm,50mm",
        "--samples",
        "3000",
    ],
}
