"""hapjax: JAX Monte-Carlo engine for touch-attention models of active haptic exploration.

Reimplements Martins, Ferreira & Dias (IROS 2014). The public API is importable from here:

    import hapjax
    run = hapjax.simulate("II", trials=1000)             # exploration trials (Table II)
    table = hapjax.load_table()                          # the shipped, fitted material table
    counts = hapjax.confusion_counts(table, 400)          # Table I
    res = hapjax.sweep("explore", 20, {"noise": [0, 0.5, 1]})   # a sweep; res.frame() a DataFrame
    hapjax.reproduce("results")                           # every published result

Packages: `model` (the paper's equations: perception π_per, target π_tar, readings, policies,
params, materials, scenarios), `engine` (the trial kernels, random streams, chunked runs,
devices and processes), `studies` (simulate, confusion, sweeps, YAML studies, sensitivity,
reproduce, calibrate, bench), `io` (CLI, plots, report).
"""

__version__ = "0.1.0"

_EXPORTS = {
    "simulate": "hapjax.studies.simulate", "ExploreRun": "hapjax.studies.simulate",
    "ExploreParams": "hapjax.model.params", "ExploreConfig": "hapjax.model.config", "PARAMS": "hapjax.model.settings",
    "register_reading": "hapjax.model.readings", "readings": "hapjax.model.readings",
    "register_policy": "hapjax.model.policies", "policies": "hapjax.model.policies", "PolicyInputs": "hapjax.model.policies",
    "MaterialTable": "hapjax.model.materials", "load_table": "hapjax.model.materials", "default_table": "hapjax.model.materials",
    "Scenario": "hapjax.model.scenarios", "load_scenario": "hapjax.model.scenarios", "make_scenario": "hapjax.model.scenarios",
    "HapjaxError": "hapjax.errors",
    "run_batch": "hapjax.engine.kernels", "trial_keys": "hapjax.engine.kernels",
    "confusion_counts": "hapjax.studies.confusion",
    "reproduce": "hapjax.io.api", "ReproduceConfig": "hapjax.studies.reproduce",
    "sweep": "hapjax.io.api", "SweepResults": "hapjax.io.api",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):  # lazy: `import hapjax` stays cheap and free of import cycles
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'hapjax' has no attribute {name!r}")
