"""The module paths the README documents keep working after the renovation (issue 13).

``identification.tables``, ``.html_report``, ``.sensitivity`` and
``.frequency`` moved into the rooms ``identification.report`` and
``identification.studies``; the old paths are aliases of the same module
objects (so a monkeypatch or an attribute set through either is seen by
both), and ``identification.lanechange`` became a package that re-exports its
fit's public names.
"""

import importlib

import pytest

ALIASES = {
    "identification.tables": "identification.report.tables",
    "identification.html_report": "identification.report.html",
    "identification.sensitivity": "identification.studies.sensitivity",
    "identification.frequency": "identification.studies.frequency",
}


@pytest.mark.parametrize("old", sorted(ALIASES))
def test_old_module_path_is_the_room_module(old):
    assert importlib.import_module(old) is importlib.import_module(ALIASES[old])


def test_readme_names_import_from_their_documented_paths():
    import identification
    import steerfeel
    from identification.lanechange import cross_validate, fit_lanechange
    from identification.lanechange.fit import cross_validate as cv
    from steerfeel.simulation import simulate

    assert cv is cross_validate and callable(fit_lanechange) and callable(simulate)
    for name in ("box_jenkins", "profile_interval", "identify", "fit_cohort"):
        assert callable(getattr(identification, name)), name
    for name in (
        "Experiment",
        "EXPERIMENTS",
        "DriverParams",
        "DriverModel",
        "plant",
        "internal_model",
        "trial",
        "resolve_experiment",
        "TrialData",
        "PARAMETER_SETS",
    ):
        assert hasattr(steerfeel, name), name
    import identification.tables as tables

    assert callable(tables.write_tables)
