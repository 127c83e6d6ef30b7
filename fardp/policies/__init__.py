"""Policies, one folder each (``<name>/config.py`` + ``<name>/model.py``), found through the registry."""
