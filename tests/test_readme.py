import re
from pathlib import Path

from .analysis_stores import seed_dataset, write_store
from .docs_text import README, ROOT, generated_table, pages, python_blocks, section


def test_analysis_example_runs_on_a_store(tmp_path, monkeypatch, capsys):
    (code,) = python_blocks(section("analysis"))
    monkeypatch.chdir(tmp_path)
    write_store(seed_dataset(frequency=[10.0, 30.0, 100.0]), Path("results") / "grid.zarr")
    exec(compile(code, "docs (analysis)", "exec"), {})
    out = capsys.readouterr().out
    assert "('direction', 'forcing', 'frequency', 'amplitude', 'tool_mass', 'kind')" in out
    assert "146.85" in out  # D_K of the total energy input at the seed point
    assert "Empty DataFrame" in out  # no missing cases in a complete store


def test_schema_table_is_the_registry_of_variables():
    from hte_sweep.results.variables import schema_table

    assert generated_table("variables") == schema_table()


def test_config_reference_is_the_study_schema():
    from hte_sweep.study.schema import reference_table

    assert generated_table("config-reference") == reference_table()


def test_integrator_table_is_the_registry_of_integrators():
    from hte_sweep.engine.integrators import table

    assert generated_table("integrators") == table()


def test_forcing_kinds_table_is_the_registry_of_forcing_kinds():
    from hte_sweep.engine.forcing import table

    assert generated_table("forcing-kinds") == table()


def test_the_waveforms_examples_run():
    import yaml

    from hte_sweep.engine import forcing

    from .docs_text import yaml_blocks

    text = section("waveforms")
    (block,) = yaml_blocks(text)
    waveforms = forcing.parse(yaml.safe_load(block)["forcing"], ROOT / "configs")
    assert [w.name for w in waveforms] == ["sine", "rotary", "percussive"]
    assert waveforms[0] == forcing.SINE and len(waveforms[2].components) == 10
    (code,) = python_blocks(text)
    exec(compile(code, "docs (waveforms)", "exec"), {"hte_sweep": __import__("hte_sweep")})


def test_every_path_of_the_organisation_section_exists():
    root = ROOT
    paths = re.findall(r"`([\w/]+(?:\.py|/))`", section("organisation"))
    assert len(paths) > 15
    for path in paths:
        where = root / path if path.startswith(("tests/", "docs/")) else root / "hte_sweep" / path
        assert where.exists(), path


def test_modules_outside_the_public_api_say_they_are_internal():
    import importlib
    import pkgutil

    import hte_sweep

    public = {
        "hte_sweep",
        "hte_sweep.analysis",
        "hte_sweep.analysis.ratios",
        "hte_sweep.engine.forcing",
        "hte_sweep.engine.integrators",
        "hte_sweep.results.variables",
        "hte_sweep.accessor",
    }  # the package, the registries it exports as submodules and the accessor ds.hte
    public |= {"hte_sweep.engine.integrators.base", "hte_sweep.engine.forcing.base"}  # the interfaces to implement
    for module in pkgutil.walk_packages(hte_sweep.__path__, "hte_sweep."):
        doc = importlib.import_module(module.name).__doc__ or ""
        assert ("Internal:" in doc) == (module.name not in public), module.name


def test_nothing_points_outside_the_repository():
    root = ROOT
    files = [
        *pages(),
        *root.glob("hte_sweep/**/*.py"),
        *root.glob("hte_sweep/study/data/*"),
        *root.glob("tests/*.py"),
        *root.glob("benchmarks/**/*.py"),
        *root.glob("configs/*"),
    ]
    for path in files:
        text = path.read_text()
        if path.parent == root / "docs":  # a link between pages is relative to docs/
            text = re.sub(r"\]\(physics\.md(#[\w-]*)?\)", "]", text)
        for cited in re.findall(r"\b([\w/]*physics\.md)", text):
            assert cited == "docs/physics.md", (path, cited)


def test_every_link_between_pages_finds_its_page():
    for path in pages():
        for target in re.findall(r"\]\(([^)#\s]+\.md)(?:#[\w-]*)?\)", path.read_text()):
            assert (path.parent / target).is_file(), (path.name, target)


def test_the_readme_links_every_page_and_the_site_lists_it():
    linked = set(re.findall(r"\]\(docs/([\w-]+\.md)", README.read_text()))
    nav = set(re.findall(r":\s+([\w-]+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), re.M))
    pages_ = {path.name for path in pages()[1:]}
    assert linked == pages_ and nav == pages_, (pages_ - linked, pages_ - nav)
