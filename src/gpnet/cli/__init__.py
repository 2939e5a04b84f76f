"""The ``gpnet`` command line (typer).  Nothing imports this package but the entry point."""
