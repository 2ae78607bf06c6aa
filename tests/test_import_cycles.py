"""No two anomap modules import each other (lazy imports inside functions included): such a
pair is a cycle that only the lazy import kept from failing at import time."""

from __future__ import annotations

#: A stage module re-exporting names that moved into jobs/ (module ``__getattr__``), for one
#: release; these pairs go with the shims.
SHIM_PAIRS = {
    ("anomap.rig.thermal_offset", "anomap.jobs.calibrate"),
    ("anomap.change.history", "anomap.jobs.history"),
}


def test_no_two_modules_import_each_other() -> None:
    import grimp

    graph = grimp.build_graph("anomap")
    pairs = {
        (a, b)
        for a in graph.modules
        for b in graph.find_modules_directly_imported_by(a)
        if a < b and a in graph.find_modules_directly_imported_by(b)
    }
    assert pairs - SHIM_PAIRS == set()
