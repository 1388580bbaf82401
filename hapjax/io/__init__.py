"""IO at the edge: the command line (`cli`, `commands/`), figures (`plots/`), REPORT.md and animations."""
