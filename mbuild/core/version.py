"""The package's version, on the lowest floor so that every floor may name it (the report page, the
command line) without importing the package's front door; pyproject.toml reads it from here."""

__version__ = "0.1.0"
