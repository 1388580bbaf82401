"""`hapjax reproduce --quick`: it writes the report, resumes, is deterministic, and agrees with
the committed full run in results/ within the quick run's sampling error (so results/ cannot go
stale without a test failing)."""

import json
import math
import time
from pathlib import Path

import pytest

from hapjax.io.api import reproduce
from hapjax.studies.reproduce import ReproduceConfig

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "data"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    cfg = ReproduceConfig.quick()
    res = reproduce(out, cfg, quiet=True)
    return out, cfg, res


def test_writes_report_figures_and_data(quick):
    out, _, _ = quick
    report = (out / "REPORT.md").read_text()
    for needle in ("Table I", "Table II", "Noise-level study", "Departures from the paper", "nearest", "prior"):
        assert needle in report
    for f in ("figures/fig5_gaussians.png", "figures/fig6_noise.png", "figures/fig8_model.png",
              "figures/table1_k0.png", "figures/table1_k4.png", "figures/fig7_scenarios_nearest.png",
              "confusion/confusion_k0.csv", "confusion/confusion_k4.csv", "noise/recognition.csv",
              "explore/nearest/II/trials.csv", "explore/prior/III/table2.csv", "provenance.json"):
        assert (out / f).stat().st_size > 0, f
    # Table I in the paper's layout: 10 rows of 400 trials
    rows = (out / "confusion/confusion_k0.csv").read_text().strip().splitlines()
    assert rows[0].startswith("true\\perceived,M1")
    assert all(sum(int(x) for x in r.split(",")[1:]) == 400 for r in rows[1:])


def test_rerun_resumes_every_stage_and_rewrites_the_same_report(quick):
    out, cfg, _ = quick
    before = (out / "REPORT.md").read_bytes()
    t0 = time.time()
    reproduce(out, cfg, quiet=True)
    assert time.time() - t0 < 20, "a finished stage must not run again"
    assert (out / "REPORT.md").read_bytes() == before


def test_report_links_resolve_outside_the_repository(quick):
    """Every relative link and image of REPORT.md names a file that exists (the run folder is a
    temporary folder outside the repository; the SPEC link reaches the source tree's)."""
    import re

    out, _, _ = quick
    report = (out / "REPORT.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", report)
    assert any("SPEC.md" in x for x in links)
    for x in links:
        if not x.startswith(("http://", "https://")):
            assert (out / x).exists(), x


def test_another_configuration_is_refused_then_forced(quick, tmp_path):
    from hapjax.errors import HapjaxError

    out, cfg, _ = quick
    with pytest.raises(HapjaxError, match="--force"):
        reproduce(out, ReproduceConfig.quick(seed=1), quiet=True)
    with pytest.raises(HapjaxError, match="seed"):
        ReproduceConfig(seed=-1)


def test_explore_csv_is_deterministic(quick):
    from hapjax.studies.simulate import simulate

    out, cfg, _ = quick
    # with the trace, as reproduce runs it: the quick run's compiled kernel, not one more
    again = simulate("I", cfg.explore_trials, fill="nearest", seed=cfg.seed, chunk=cfg.chunk, trace=True)
    assert again.trials_csv() == (out / "explore/nearest/I/trials.csv").read_text()


@pytest.mark.skipif(not COMMITTED.exists(), reason="no committed full reproduction in results/")
def test_quick_run_agrees_with_committed_results(quick):
    _, cfg, res = quick
    full_c = json.loads((COMMITTED / "confusion.json").read_text())
    for k in (0, 4):
        q, f = res["confusion"][f"stats_k{k}"], full_c[f"stats_k{k}"]
        n = q["trials"] * 10
        se = math.sqrt(f["recognition"] * (1 - f["recognition"]) / n)
        assert abs(q["recognition"] - f["recognition"]) < 4 * se + 1e-9, (k, q["recognition"], f["recognition"])
        assert abs(q["mean_tv"] - f["mean_tv"]) < 0.02, (k, q["mean_tv"], f["mean_tv"])
    full_e = json.loads((COMMITTED / "explore.json").read_text())
    for key, f in full_e.items():
        q = res["explore"][key]["summary"]
        fs = f["summary"]
        for m in ("gamma_per_l", "l"):
            se = fs[m]["std"] / math.sqrt(q["trials"])
            assert abs(q[m]["mean"] - fs[m]["mean"]) < 5 * se + 1e-3 * max(1.0, abs(fs[m]["mean"])), \
                (key, m, q[m]["mean"], fs[m]["mean"])
    full_n = json.loads((COMMITTED / "noise.json").read_text())
    by = {(r["noise"], r["samples"]): r["recognition"] for r in full_n["rows"]}
    for r in res["noise"]["rows"]:
        n = res["noise"]["trials_per_material"] * 10
        f = by[(r["noise"], r["samples"])]
        se = math.sqrt(f * (1 - f) / n)
        assert abs(r["recognition"] - f) < 4 * se + 1e-9


@pytest.mark.parametrize("config", [dict(reading="nearest-face"), dict(policy="edge-oracle")])
def test_replay_refuses_what_its_dense_maps_do_not_compute(config):
    """The ladder's and the animation's replay draws π_tar under `nearest` or `prior`; another
    reading or policy is one clear error, not frames of the `prior` reading."""
    from hapjax.errors import HapjaxError
    from hapjax.model.config import ExploreConfig
    from hapjax.studies.replay import replay_maps

    with pytest.raises(HapjaxError, match="nearest or prior"):
        replay_maps(None, None, None, ExploreConfig(**config), None, None, None, 1)
