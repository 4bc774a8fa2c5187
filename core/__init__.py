"""hristudy framework core: components, plugins, study files, scheduler, results, CLI."""

from importlib import metadata

try:
    __version__ = metadata.version("hristudy")
except metadata.PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0+unknown"

__all__ = ["__version__"]
