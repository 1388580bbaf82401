"""`hapjax reproduce`: every published result of the paper, on the built-in defaults, in one call.

Stages (each resumable: a finished stage leaves `OUT/.stages/NAME.json` with the hash of its
configuration and is skipped when the same configuration runs again):

1. materials   — the material table used and how it was fitted (Fig. 5 analogue).
2. confusion   — Table I: 400 trials per material (the paper's layout) and a large run for the
                 row distances and recognition rates.
3. noise       — the noise-level study (Fig. 6): recognition at several λ for 1 and 5 samples.
4. explore     — Table II: 10 trials per scenario in the paper's layout, and a large run for both
                 readings of unvisited voxels; benchmark paths and visit maps (Fig. 7 d–i).
5. figures     — inhibition profile and Beta likelihoods (Fig. 8).
6. animation   — one GIF per scenario: material map, S, U, I and the score, touch by touch.
7. report      — REPORT.md, written from the stages' JSON.

CSV outputs are byte-identical for the same seed; wall times live in `provenance.json` only.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hapjax.model.config import FILLS  # noqa: F401  (the two SPEC readings reproduce runs)

SCENARIOS = ("I", "II", "III")


@dataclass(frozen=True)
class ReproduceConfig:
    """What `reproduce` runs. `quick()` is the CI-sized version."""

    seed: int = 0
    confusion_trials: int = 400          # per material, the paper's Table I
    confusion_stats_trials: int = 4000   # per material, for distances and rates
    noise_levels: tuple = (0.25, 0.5, 1.0)
    noise_trials: int = 4000
    table2_trials: int = 10
    explore_trials: int = 1000           # per scenario and reading
    animate: bool = True
    default_fill: str = "nearest"
    chunk: int = 256
    params: tuple = ()                   # (name, value) of a parameter file: the explore stage's traced values

    def __post_init__(self):
        from hapjax.errors import HapjaxError

        if not (isinstance(self.seed, (int, np.integer)) and 0 <= self.seed < 2**32):
            raise HapjaxError(f"seed={self.seed!r} must be an integer in 0..{2**32 - 1}")

    @staticmethod
    def quick(seed: int = 0) -> "ReproduceConfig":
        return ReproduceConfig(seed=seed, confusion_stats_trials=1000, noise_trials=400,
                               explore_trials=32, animate=False, chunk=32)

    def stage_hash(self, stage: str) -> str:
        """Hash of the stage, this configuration and the package's code and data: a stage done by
        other code (a changed model) is never taken as done."""
        blob = json.dumps({"stage": stage, "config": asdict(self), "code": _code_fingerprint()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _code_fingerprint() -> str:
    root = Path(__file__).resolve().parents[1]      # the hapjax package
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.suffix in (".py", ".yaml", ".csv") and "__pycache__" not in p.parts:
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _atomic_write(path: Path, text: str):
    from hapjax.engine.runner import atomic_write_text

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)


def _save_fig(fn, path: Path, *args, **kw):
    """Draw one figure with `fn` (a method of the io layer's drawer; None: data only) atomically."""
    if fn is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fn(*args, path=tmp, **kw)
    os.replace(tmp, path)


def _csv(rows: list[list]) -> str:
    return "".join(",".join(str(x) for x in r) + "\n" for r in rows)


# ------------------------------------------------------------------------------------ stages


def stage_materials(cfg, out: Path, table, log, draw) -> dict:
    from hapjax.model.materials import default_table_metadata

    _atomic_write(out / "materials.csv", table.to_csv())
    meta = default_table_metadata()
    _save_fig(draw and draw.gaussians, out / "figures" / "fig5_gaussians.png", table)
    return {"provenance": meta}


def stage_confusion(cfg, out: Path, table, log, draw) -> dict:
    from hapjax.studies.calibrate import recognition
    from hapjax.studies.confusion import (
        confusion_counts,
        format_confusion_csv,
        paper_confusion,
        row_tv,
    )

    paper = (paper_confusion(1), paper_confusion(5))
    res = {}
    for trials, tag in ((cfg.confusion_trials, "table"), (cfg.confusion_stats_trials, "stats")):
        counts = np.asarray(confusion_counts(table, trials, samples=(1, 5), noises=(0.5,), seed=cfg.seed,
                                             progress=log.progress))[0]
        for j, k in enumerate((0, 4)):
            tv = row_tv(counts[j], paper[j])
            res[f"{tag}_k{k}"] = dict(trials=trials, counts=counts[j].tolist(), row_tv=tv.tolist(),
                                      mean_tv=float(tv.mean()), recognition=recognition(counts[j]),
                                      per_material=(np.diag(counts[j]) / trials).tolist())
            if tag == "table":
                _atomic_write(out / "confusion" / f"confusion_k{k}.csv", format_confusion_csv(counts[j]))
                _save_fig(draw and draw.confusion_pair, out / "figures" / f"table1_k{k}.png", counts[j], paper[j],
                          f"Table I, {1 if k == 0 else 5} sample{'s' if k else ''} (k={k}), λ=0.5")
    res["paper"] = {f"k{k}": dict(recognition=recognition(paper[j])) for j, k in enumerate((0, 4))}
    rows = [["samples", "trials", "mean_row_tv", "recognition", "paper_recognition"]]
    for k in (0, 4):
        r = res[f"stats_k{k}"]
        rows.append([k + 1, r["trials"], f"{r['mean_tv']:.4f}", f"{r['recognition']:.4f}",
                     f"{res['paper'][f'k{k}']['recognition']:.4f}"])
    _atomic_write(out / "confusion" / "summary.csv", _csv(rows))
    return res


def stage_noise(cfg, out: Path, table, log, draw) -> dict:
    from hapjax.studies.confusion import confusion_counts, wilson_interval

    counts = np.asarray(confusion_counts(table, cfg.noise_trials, samples=(1, 5), noises=cfg.noise_levels,
                                         seed=cfg.seed, progress=log.progress))
    n = cfg.noise_trials * counts.shape[-1]
    rows = [["noise", "samples", "recognition", "ci_low", "ci_high"]]
    res = {"levels": list(cfg.noise_levels), "trials_per_material": cfg.noise_trials, "rows": []}
    for i, lam in enumerate(cfg.noise_levels):
        for j, s in enumerate((1, 5)):
            correct = int(np.trace(counts[i, j]))
            rate = correct / n
            lo, hi = (float(x) for x in wilson_interval(correct, n))
            rows.append([lam, s, f"{rate:.4f}", f"{lo:.4f}", f"{hi:.4f}"])
            res["rows"].append(dict(noise=lam, samples=s, recognition=rate, ci=[lo, hi]))
    _atomic_write(out / "noise" / "recognition.csv", _csv(rows))
    _save_fig(draw and draw.noise_bars, out / "figures" / "fig6_noise.png", counts, cfg.noise_levels, (1, 5),
              cfg.noise_trials)
    return res


def stage_explore(cfg, out: Path, table, log, draw) -> dict:
    from hapjax.studies.simulate import PAPER_MEANS, simulate, table2_rows

    res = {}
    for fill in FILLS:
        scs, counts = [], []
        for name in SCENARIOS:
            t0 = time.time()
            run = simulate(name, cfg.explore_trials, table=table, fill=fill, seed=cfg.seed, chunk=cfg.chunk,
                           trace=True, progress=log.progress, params=dict(cfg.params) or None)
            dt = time.time() - t0
            d = out / "explore" / fill / name
            _atomic_write(d / "trials.csv", run.trials_csv())
            rows10 = table2_rows(run, cfg.table2_trials)
            keys = ["row", "l", "gamma", "gamma_per_l", "paper_l", "paper_gamma", "paper_gamma_per_l"]
            _atomic_write(d / "table2.csv", _csv([keys] + [[r.get(k, "") for k in keys] for r in rows10]))
            s = run.summary()
            res[f"{fill}/{name}"] = dict(summary=s, table2=rows10, paper=PAPER_MEANS[name])
            log(f"  explore {name:>3} {fill:>7}: Γ/l = {s['gamma_per_l']['mean']:.3f} cm, "
                f"l = {s['l']['mean']:.1f}, covered {100 * s['covered_rate']:.0f} % ({dt:.1f} s)")
            scs.append(run.scenario)
            counts.append(run.visit_counts())
            if fill == cfg.default_fill:
                np.savez_compressed(out / "explore" / fill / name / "trial0.npz", path=run.path[0], e=run.e[0],
                                    c=run.c[0], l=run.l[0])
        _save_fig(draw and draw.scenarios, out / "figures" / f"fig7_scenarios_{fill}.png", scs, counts=counts,
                  fill_label=f"({fill}, {cfg.explore_trials} trials)", names=table.names,
                  trials=cfg.explore_trials)
    return res


def stage_figures(cfg, out: Path, table, log, draw) -> dict:
    from hapjax.model.params import ExploreParams

    _save_fig(draw and draw.model, out / "figures" / "fig8_model.png", ExploreParams())
    return {}


def stage_animation(cfg, out: Path, table, log, draw) -> dict:
    if not cfg.animate:
        return {"skipped": "quick run"}
    if draw is None:
        return {"skipped": "data only"}
    from hapjax.model.config import ExploreConfig
    from hapjax.model.params import ExploreParams
    from hapjax.model.scenarios import load_scenario

    files = []
    for name in SCENARIOS:
        z = np.load(out / "explore" / cfg.default_fill / name / "trial0.npz")
        sc = load_scenario(name, table)
        path = out / "figures" / f"animation_{name}.gif"
        tmp = path.with_name(path.stem + ".tmp.gif")
        draw.animation(table, sc, ExploreParams().as_arrays(), ExploreConfig(fill=cfg.default_fill),
                      z["path"], z["e"], z["c"], int(z["l"]), tmp)
        os.replace(tmp, path)
        files.append(path.name)
    return {"files": files}


def stage_ladder(cfg, out: Path, table, log, draw) -> dict:
    """The ladder behind Table II's l: trial 0 of Scenario I under `nearest`, replayed with the
    dense reference; how often the next touch crosses the edge to the voxel of highest S, and
    the S map at the first such step after the path has settled on the edge (figure)."""
    from hapjax.model.config import ExploreConfig
    from hapjax.model.params import ExploreParams
    from hapjax.model.scenarios import load_scenario
    from hapjax.studies.replay import replay_maps

    sc = load_scenario("I", table)
    z = np.load(out / "explore" / "nearest" / "I" / "trial0.npz")
    path, l = z["path"], int(z["l"])
    _, _, Om, S, _, _ = replay_maps(table, sc, ExploreParams().as_arrays(), ExploreConfig("nearest"),
                                    path, z["e"], z["c"], l)
    m = np.asarray(sc.materials)
    cross, at_max, first = 0, 0, None
    unvisited = np.ones(m.shape, bool)
    for j in range(l - 1):
        unvisited[tuple(path[j])] = False
        a, b = tuple(path[j]), tuple(path[j + 1])
        crosses = bool(m[a] != m[b])
        is_max = bool(unvisited[b] and S[j][b] >= S[j][unvisited].max())   # the best S not yet touched
        cross += int(crosses)
        at_max += int(crosses and is_max)
        if first is None and j >= 6 and crosses and is_max:
            first = j
    res = {"trial": 0, "l": l, "crossings": cross, "crossings_at_max_S": at_max, "steps": l - 1,
           "edge_columns": int(len({int(p[0]) for p in path[:l]})), "figure_touch": first}
    if first is not None:
        edge = m[:, :, 0] == int(np.asarray(sc.task)[0])
        _save_fig(draw and draw.ladder, out / "figures" / "ladder_S.png", S[first][:, :, 0], Om[first][:, :, 0],
                  path[:first + 1, :2], path[first + 1, :2], edge,
                  title=f"Scenario I, nearest, trial 0 after touch {first} (dashed: the true edge)\nnext target: "
                        f"the untouched voxel across the edge, S = {S[first][tuple(path[first + 1])]:.2f}, "
                        "the highest of the voxels not yet touched")
    log(f"  ladder: {cross} of {l - 1} steps cross the edge, {at_max} of them to the untouched voxel of highest S")
    return res


STAGES = (("materials", stage_materials), ("confusion", stage_confusion), ("noise", stage_noise),
          ("explore", stage_explore), ("figures", stage_figures), ("ladder", stage_ladder),
          ("animation", stage_animation))


class _Log:
    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.progress = not quiet

    def __call__(self, msg: str):
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)


#: What `reproduce` writes in its folder (and what `force` may remove there). Other commands'
#: folders beside them (results/bench, results/studies) are left alone.
OWNED = ("REPORT.md", "materials.csv", "provenance.json", "confusion", "noise", "explore", "figures", "data",
         ".stages")


def reproduce(out: str | Path = "results", cfg: ReproduceConfig | None = None, quiet: bool = False,
              force: bool = False, draw=None) -> dict:
    """Run every stage (resuming finished ones) and write REPORT.md under `out`.

    `draw` draws the figures and writes REPORT.md (`hapjax.io.draw.DRAW`, which `hapjax.reproduce`
    and the CLI pass); None writes the data only.

    A folder holding a reproduction of another configuration (or one from before the folder kept
    its run record) is refused unless `force`, which removes the files of the earlier run.

    Returns:
      {stage: its JSON result}.
    """
    from hapjax.engine.runner import claim_folder
    from hapjax.model.materials import load_table

    cfg = cfg or ReproduceConfig()
    out = Path(out)
    table = load_table(None)  # the paper's results on the shipped default table
    claim_folder(out, "reproduce", asdict(cfg), OWNED, force=force)
    log = _Log(quiet)
    results, times = {}, {}
    for i, (name, fn) in enumerate(STAGES):
        marker = out / ".stages" / f"{name}.json"
        h = cfg.stage_hash(name) + ("" if draw is not None else "-data")
        if marker.exists():
            done = json.loads(marker.read_text())
            if done.get("hash") == h:
                log(f"[{i + 1}/{len(STAGES)}] {name}: done earlier, kept")
                results[name] = done["result"]
                times[name] = done.get("seconds", 0.0)
                continue
        log(f"[{i + 1}/{len(STAGES)}] {name} …")
        t0 = time.time()
        res = fn(cfg, out, table, log, draw)
        times[name] = round(time.time() - t0, 2)
        results[name] = res
        _atomic_write(out / "data" / f"{name}.json", json.dumps(res, indent=1, sort_keys=True) + "\n")
        _atomic_write(marker, json.dumps({"hash": h, "result": res, "seconds": times[name]}) + "\n")
        log(f"    {name}: {times[name]:.1f} s")
    if draw is not None:
        _atomic_write(out / "REPORT.md", draw.report(cfg, results, out))
    _atomic_write(out / "provenance.json", json.dumps(_provenance(cfg, times), indent=1) + "\n")
    log(f"wrote {out}/REPORT.md")
    return results


def _provenance(cfg, times) -> dict:
    import platform
    import subprocess

    import jax

    from hapjax import __version__

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                                cwd=Path(__file__).resolve().parent).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return dict(config=asdict(cfg), hapjax=__version__, jax=jax.__version__, git_commit=commit,
                machine=f"{platform.machine()} {platform.processor()} ({os.cpu_count()} cores)",
                devices=[str(d) for d in jax.devices()], stage_seconds=times,
                total_seconds=round(sum(times.values()), 1), when=time.strftime("%Y-%m-%d %H:%M:%S"))

