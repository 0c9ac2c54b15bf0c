"""The version: one number in pyproject.toml, the installed package's, the command's and the changelog's."""

import re
import tomllib

from click.testing import CliRunner

from hte_sweep import __version__
from hte_sweep.cli import main

from .docs_text import ROOT

PROJECT_VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_version_option_prints_the_name_and_the_version():
    result = CliRunner().invoke(main, ["--version"])
    assert result.exit_code == 0, result.output
    assert result.output == f"hte-sweep {__version__}\n"


def test_the_installed_package_is_the_version_of_pyproject():
    # The version comes from the installed metadata: an install older than pyproject.toml's
    # version (pip install -e . renews it) would record the wrong version in every store.
    assert __version__ == PROJECT_VERSION, f"installed {__version__}, pyproject.toml says {PROJECT_VERSION}"


def test_the_changelog_starts_with_this_version():
    releases = re.findall(r"^## \[([^\]]+)\]", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert releases[0] == PROJECT_VERSION and "0.1.0" in releases
