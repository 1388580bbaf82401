"""Subcommands of the `hapjax` CLI, one module each (discovered automatically)."""
