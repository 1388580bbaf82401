"""JAX configuration for the whole test suite, set once before jax is imported anywhere."""
import os

# Two host devices so sharding tests can run on a CPU-only machine; float32 everywhere.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# no persistent compilation cache in tests (the CLI enables one by default): hermetic runs
os.environ.setdefault("HAPJAX_CACHE", "off")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", False)
