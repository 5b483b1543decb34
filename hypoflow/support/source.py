"""Where the running package comes from: the checkout it was imported from, and its version.

pyproject.toml is the one source of the version.  An installed hypoflow reports the version its
metadata recorded; a checkout on ``PYTHONPATH`` and not installed (``./in-env`` runs it so) reads
it from the checkout's own pyproject.toml.
"""

import tomllib
from importlib import metadata
from pathlib import Path

#: the version reported when neither the metadata nor a checkout's pyproject.toml gives one
UNKNOWN_VERSION = "0+unknown"


def checkout() -> Path | None:
    """The top of the source checkout this package was imported from (the directory holding
    pyproject.toml beside ``hypoflow/``), or None when it was imported from elsewhere."""
    top = Path(__file__).resolve().parents[2]
    return top if (top / "pyproject.toml").is_file() and (top / "hypoflow").is_dir() else None


def checkout_version(top: Path) -> str | None:
    """``project.version`` in ``top``/pyproject.toml when that project is hypoflow, else None."""
    with open(top / "pyproject.toml", "rb") as f:
        project = tomllib.load(f).get("project", {})
    return project.get("version") if project.get("name") == "hypoflow" else None


def version() -> str:
    """The installed distribution's version; not installed, the version in the pyproject.toml of
    the checkout the package was imported from; otherwise :data:`UNKNOWN_VERSION`."""
    try:
        return metadata.version("hypoflow")
    except metadata.PackageNotFoundError:
        top = checkout()
        found = checkout_version(top) if top is not None else None
        return found or UNKNOWN_VERSION
