"""The package's version, in a module of its own so that every floor can name it without
importing the front door (``contact_viewer/__init__.py``, which sits above the commands)."""

__version__ = "0.1.0"
