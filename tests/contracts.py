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

#: `magbots stiffness --json` (issue 10's keys, then the check readings and the axial limit)
STIFFNESS_KEYS = frozenset(
    {
        "effective_stiffness_kPa",
        "strain",
        "force_N",
        "field_mT",
        "converged",
        "warnings",
        "strain_check",
        "axial_limit_kPa",
        "work_mJ",
        "energy_change_mJ",
    }
)
