"""Maintenance scripts, each run as ``python scripts/<name>.py`` (a package only so that the type
checker names them ``scripts.<name>``)."""
