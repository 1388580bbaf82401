"""The top-level Python API of whole studies: `hapjax.sweep` and `hapjax.reproduce`.

They run a study of `hapjax.studies` and hand it the io layer's drawer, so that their folders
hold the same figures as the CLI's; the results come back as data (pandas DataFrames).

    >>> import hapjax
    >>> res = hapjax.sweep("explore", trials=20, sets={"noise": [0, 0.5, 1]}, scenarios=["II"])
    >>> res.frame()                    # one row per setting: means and 95 % intervals
    >>> res.frame(trials=True)         # one row per trial
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hapjax.errors import HapjaxError


@dataclass
class SweepResults:
    """A finished sweep: its folder and plan, its results as DataFrames.

    Attributes:
      out: the run folder (results.csv, trials/, config.yaml, the figure).
      plan: the sweep's plan (`hapjax.studies.sweep.Plan`): settings, axes, the resolved config.
    """

    out: Path
    plan: object

    def frame(self, trials: bool = False):
        """The results as a pandas DataFrame.

        Args:
          trials: False: one row per setting (results.csv: the swept values, each metric's mean,
            std and 95 % interval); True: one row per trial (every trials/setting_NNNN.csv, each
            row starting with its setting and parameter values).
        """
        import pandas as pd

        if not trials:
            return pd.read_csv(self.out / "results.csv", keep_default_na=True)
        files = sorted((self.out / "trials").glob("setting_*.csv"))
        if not files:
            raise HapjaxError(f"{self.out}: no per-trial files (the sweep ran without outputs 'trials')")
        return pd.concat([pd.read_csv(f) for f in files], ignore_index=True)

    def __repr__(self) -> str:
        return (f"SweepResults({self.plan.spec.study}, {self.plan.n_settings} settings × "
                f"{self.plan.spec.trials} trials, out={str(self.out)!r})")


def sweep(study: str = "explore", trials: int = 10, sets=None, *, scenarios=None, design=None,
          materials=None, seed: int = 0, out=None, chunk: int | None = None, force: bool = False,
          quiet: bool = True, plot: bool = True, n_devices: int | None = None) -> SweepResults:
    """Run (or resume) a sweep, as `hapjax sweep` does, and return its results.

    Args:
      study: 'explore' or 'confusion'.
      trials: trials per setting (confusion: per material).
      sets: the swept values, {name: values} or [(name, values), ...]; values a list or a string
        'a,b,c' / 'start:stop:num' (`hapjax sweep --list-params` names every parameter).
      scenarios: explore's scenarios (default ['I']).
      design: explicit settings instead of `sets` (a CSV file or {name: column}).
      materials: a material table file (default: the shipped table).
      seed: base seed.
      out: the run folder (default: a new temporary folder).
      chunk: items per chunk (memory follows it).
      force: replace another run in `out`.
      quiet: no progress bar.
      plot: draw line.png / heatmap.png into `out`.
      n_devices: local devices each chunk is sharded over (default: all).

    Raises:
      HapjaxError: any invalid input, with one line naming it.
    """
    import tempfile

    from hapjax.engine.xla_cache import enable_for_api
    from hapjax.studies.sweep import DEFAULT_CHUNK, execute, make_spec, prepare_sweep

    enable_for_api()

    spec = make_spec(study, trials, sets or (), scenarios=scenarios, materials=materials, seed=seed,
                     design=design)
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="hapjax-sweep-"))
    plan, store = prepare_sweep(spec, folder, DEFAULT_CHUNK if chunk is None else chunk, force, n_devices)
    from hapjax.io.draw import DRAW

    execute(plan, store, overwrite=force, quiet=quiet, draw=DRAW if plot else None)
    return SweepResults(out=folder, plan=plan)


def reproduce(out="results", cfg=None, quiet: bool = False, force: bool = False) -> dict:
    """Every published result of the paper into `out`, figures and REPORT.md included (as
    `hapjax reproduce`; `hapjax.studies.reproduce.reproduce` with the io layer's drawer)."""
    from hapjax.engine.xla_cache import enable_for_api
    from hapjax.io.draw import DRAW
    from hapjax.studies.reproduce import reproduce as run

    enable_for_api()
    return run(out, cfg, quiet=quiet, force=force, draw=DRAW)
