"""Airship Studio's I/O side: the studio server, recordings, jobs and the CLI."""

#: the package version (pyproject.toml reads it from here); MCAP header ``library``
__version__ = "0.2.0"
