"""hapjax: JAX Monte-Carlo engine for touch-attention models of active haptic exploration.

Reimplements Martins, Ferreira & Dias (IROS 2014). The public API is importable from here:

    import hapjax
    run = hapjax.simulate("II", trials=1000)             # exploration trials (Table II)
    table = hapjax.load_table()                          # the shipped, fitted material table
    counts = hapjax.confusion_counts(table, 400)          # Table I
    hapjax.reproduce("results")                           # every published result

Submodules: `perception` (π_per), `target` (π_tar), `explore` (the trial kernels), `params`,
`materials`, `scenarios`, `confusion`, `sweep`, `runner`, `reproduce`, `plots`.
"""

__version__ = "0.1.0"

_EXPORTS = {
    "simulate": "hapjax.exploration", "ExploreRun": "hapjax.exploration",
    "ExploreParams": "hapjax.params", "ExploreConfig": "hapjax.params", "PARAMS": "hapjax.params",
    "MaterialTable": "hapjax.materials", "load_table": "hapjax.materials", "default_table": "hapjax.materials",
    "Scenario": "hapjax.scenarios", "load_scenario": "hapjax.scenarios", "make_scenario": "hapjax.scenarios",
    "HapjaxError": "hapjax.errors",
    "run_batch": "hapjax.explore", "trial_keys": "hapjax.explore",
    "confusion_counts": "hapjax.confusion",
    "reproduce": "hapjax.reproduce", "ReproduceConfig": "hapjax.reproduce",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):  # lazy: `import hapjax` stays cheap and free of import cycles
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'hapjax' has no attribute {name!r}")
