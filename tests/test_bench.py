"""`hapjax bench` measures cold compiles: the persistent compilation cache is off while it runs."""

from __future__ import annotations

import jax
import pytest

from hapjax.studies import bench


@pytest.mark.parametrize("before", [True, False])
def test_cold_turns_the_compilation_cache_off_and_restores_it(before):
    seen = []

    @bench._cold
    def probe(fail=False):
        seen.append(jax.config.jax_enable_compilation_cache)
        if fail:
            raise RuntimeError("boom")
        return 7

    was = jax.config.jax_enable_compilation_cache
    jax.config.update("jax_enable_compilation_cache", before)
    try:
        assert probe() == 7
        assert jax.config.jax_enable_compilation_cache is before
        with pytest.raises(RuntimeError):
            probe(fail=True)
        assert jax.config.jax_enable_compilation_cache is before
        assert seen == [False, False]
    finally:
        jax.config.update("jax_enable_compilation_cache", was)
    assert bench.explore.__wrapped__ is not None and bench.perception.__wrapped__ is not None


def _row(study, kernel, batch, per_s, **kw):
    base = dict(timestamp="2026-12-16T18:00:00+00:00", study=study, scenario="II", fill="nearest",
                kernel=kernel, batch=batch, trials=64, work=100, repeats=3, median_s=1.0, all_s="1 1 1",
                per_s=per_s, compile_s=2.5, peak_rss_mb=900.0, over_numpy="", over_dense="",
                jax="0.10.2", backend="cpu", devices=1, processor="x86_64", cpus=2, load_avg_1min=1.5, host="h")
    return dict(base, **kw)


def test_write_makes_bench_md_with_the_runs_rows_machine_and_command(tmp_path):
    rows = [_row("explore", "fast", 256, 432100.0, over_numpy=1500.0),
            _row("explore", "numpy", 1, 288.0),
            _row("perception", "classify_batch", 65536, 7.5e7)]
    files = bench.write(rows, tmp_path, "hapjax bench --batches 256")
    md = (tmp_path / "BENCH.md").read_text()
    assert tmp_path / "BENCH.md" in files and (tmp_path / "suite.csv").exists()
    assert "`hapjax bench --batches 256`" in md and "2026-12-16" in md and "jax 0.10.2" in md
    assert "| fast | 256 | 432,100 | 2.50 | 1500.0 |" in md
    assert "| classify_batch | 65536 | 75,000,000 |" in md
    assert md.index("## Exploration") < md.index("## Perception")
