"""Subcommands of the ``roughnav`` CLI, one module per command group."""
