"""The package as a distribution: one version (pyproject.toml's) wherever it is shown, and the
checkout it was imported from found (the result directories refuse to write over it)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

import hypoflow
from hypoflow.support import source
from hypoflow.support.source import UNKNOWN_VERSION, checkout, checkout_version

TOP = Path(__file__).resolve().parents[1]
VERSION = tomllib.loads((TOP / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]


def test_the_checkout_is_found() -> None:
    assert checkout() == TOP
    assert checkout_version(TOP) == VERSION


def test_version_is_pyprojects() -> None:
    assert hypoflow.__version__ == VERSION


def _not_installed(name: str) -> str:
    raise source.metadata.PackageNotFoundError(name)


def test_version_not_installed_is_the_checkouts(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(source.metadata, "version", _not_installed)
    assert source.version() == VERSION
    monkeypatch.setattr(source, "checkout", lambda: None)
    assert source.version() == UNKNOWN_VERSION


def test_citation_has_the_version() -> None:
    text = (TOP / "CITATION.cff").read_text(encoding="utf-8")
    assert re.findall(r"^version: *(\S+)$", text, re.M) == [VERSION]
    assert re.findall(r"^cff-version: *(\S+)$", text, re.M) == ["1.2.0"]


def test_changelog_has_the_version() -> None:
    text = (TOP / "CHANGELOG.md").read_text(encoding="utf-8")
    assert re.search(rf"^## \[{re.escape(VERSION)}\]", text, re.M)
