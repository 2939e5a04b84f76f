"""CLI commands (being written)."""


def register(app):
    """Add this stage's commands to ``app``."""
