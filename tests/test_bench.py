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
