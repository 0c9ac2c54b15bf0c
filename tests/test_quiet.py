"""``hte-sweep --quiet``: results and errors only; shell completion from click."""

from __future__ import annotations

import os
import subprocess
import sys

from click.testing import CliRunner

from hte_sweep.cli import main

ONE = "models: [iso10068_2012_model1]\ndirections: [z]\nfrequency: 30\namplitude: 200\ntool_mass: 5\nduration: 0.5\n"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_quiet_prints_results_and_errors_only(tmp_path):
    config = tmp_path / "one.yaml"
    config.write_text(ONE)
    loud = run("run", config, "--out", tmp_path / "a.zarr")
    assert loud.exit_code == 0 and "done:" in loud.stdout and "running on" in loud.stdout
    quiet = run("--quiet", "run", config, "--out", tmp_path / "b.zarr")
    assert quiet.exit_code == 0 and quiet.stdout == "" and quiet.stderr == ""
    report = run("-q", "report", tmp_path / "b.zarr")
    assert report.exit_code == 0 and report.stdout.startswith("Store: ")  # a result prints
    export = run("-q", "export", tmp_path / "b.zarr", "--out", tmp_path / "b.csv")
    assert export.exit_code == 0 and export.stdout == "" and (tmp_path / "b.csv").exists()
    bad = run("-q", "report", tmp_path / "missing.zarr")
    assert bad.exit_code == 2 and bad.stderr.startswith("error: ")


def test_shell_completion_completes_the_commands():
    env = dict(os.environ, COMP_WORDS="hte-sweep exp", COMP_CWORD="1", _HTE_SWEEP_COMPLETE="bash_complete")
    code = "import sys; sys.argv[0] = 'hte-sweep'; from hte_sweep.cli import entry; entry()"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "plain,export"
