"""The CLI's JSON contracts, written down once for every test that checks them.

These key sets are what scripts parse (README, docs/cli.md); they are kept here, apart from
the code that produces them, so that a key dropped from the output fails the tests.
"""

STATIC_KEYS = frozenset(
    {
        "scene",
        "field_mT",
        "amplitude_mm",
        "shape_mm",
        "strain_energy_mJ",
        "magnetic_energy_mJ",
        "converged",
        "warnings",
        "wall_s",
    }
)
