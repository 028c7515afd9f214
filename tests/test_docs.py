"""The docs site: every public name has a docstring, the pages' code runs, every page is in the nav.

The strict build itself (broken links, missing pages, mkdocstrings warnings) is scripts/docs.sh.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import griffe
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MKDOCS = ROOT / "mkdocs.yml"
CONF = ROOT / "torchrl_cvae" / "pipeline" / "conf"

# The package and its subpackages whose __all__ is public API. The pipeline joins when it is a
# package (it holds an __init__.py).
PACKAGES = [
    "torchrl_cvae",
    "torchrl_cvae.envs",
    "torchrl_cvae.modules",
    "torchrl_cvae.objectives",
    "torchrl_cvae.data",
    "torchrl_cvae.trainers",
    "torchrl_cvae.evaluation",
    "torchrl_cvae.record",
    "torchrl_cvae.utils",
]
if (ROOT / "torchrl_cvae" / "pipeline" / "__init__.py").exists():
    PACKAGES.append("torchrl_cvae.pipeline")


def pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


def nav_pages(entry) -> list[str]:
    """The page paths of a (nested) mkdocs nav entry."""
    if isinstance(entry, str):
        return [entry]
    if isinstance(entry, list):
        return [page for item in entry for page in nav_pages(item)]
    if isinstance(entry, dict):
        return [page for value in entry.values() for page in nav_pages(value)]
    raise TypeError(f"unexpected nav entry {entry!r}")


def mkdocs_config() -> dict:
    return yaml.safe_load(MKDOCS.read_text())


@pytest.fixture(scope="module")
def package() -> griffe.Module:
    # griffe reads the source as mkdocstrings does, so attribute docstrings (a string literal
    # after the assignment) count, as they do on the API pages.
    return griffe.load("torchrl_cvae", search_paths=[str(ROOT)], resolve_aliases=False)


@pytest.mark.parametrize("module_name", PACKAGES)
def test_every_public_name_has_a_docstring(package, module_name):
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    assert names, f"{module_name} has no __all__"
    static = package
    for part in module_name.split(".")[1:]:
        static = static.members[part]
    missing = []
    for name in names:
        obj = static.members.get(name)
        assert obj is not None, f"{module_name}.{name} is in __all__ but not defined or imported"
        target = obj.final_target if obj.is_alias else obj
        if target.docstring is None or not target.docstring.value.strip():
            missing.append(name)
    assert not missing, f"public names of {module_name} without a docstring: {missing}"


def test_every_page_is_in_the_nav():
    listed = nav_pages(mkdocs_config()["nav"])
    on_disk = {page.relative_to(DOCS).as_posix() for page in pages()}
    assert sorted(on_disk - set(listed)) == [], "pages missing from mkdocs.yml's nav"
    assert sorted(set(listed) - on_disk) == [], "nav entries without a page"
    assert len(listed) == len(set(listed)), "a page listed twice in the nav"


def test_the_api_reference_covers_every_package():
    api = {page.stem: page.read_text() for page in (DOCS / "api").glob("*.md")}
    for module_name in PACKAGES[1:]:
        stem = module_name.rsplit(".", 1)[-1]
        assert f"::: {module_name}" in api.get(stem, ""), (
            f"docs/api/{stem}.md renders {module_name}"
        )


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


PAGES_WITH_CODE = [page for page in pages() if python_blocks(page)]


@pytest.mark.parametrize("page", PAGES_WITH_CODE, ids=lambda p: p.relative_to(DOCS).as_posix())
def test_page_python_blocks_run(page, capsys):
    # The blocks of one page run in order, in one namespace, as a reader would run them.
    namespace = {"__name__": "__docs__"}
    for block in python_blocks(page):
        exec(compile(block, str(page), "exec"), namespace)
    # a block's `# torch.Size(...)` comments state what it prints
    out = capsys.readouterr().out
    for expected in re.findall(r"print\(.*\)\s+# (torch\.Size\(\[.*?\]\))", page.read_text()):
        assert expected in out


def test_some_page_has_code():
    assert any(page.name == "world-model.md" for page in PAGES_WITH_CODE)


def test_no_machine_paths():
    # Nothing committed points at this machine: no absolute paths in the docs, README or config.
    for path in [*pages(), ROOT / "README.md", MKDOCS]:
        text = path.read_text()
        for pattern in (r"/work/", r"/home/", r"/tmp/", r"/root/"):
            assert not re.search(pattern, text), f"{path.relative_to(ROOT)} mentions {pattern}"


def test_readme_links_into_the_docs_exist():
    readme = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\((docs/[^)#\s]+)(?:#[^)]*)?\)", readme)
    assert links, "the README links into the docs"
    for link in links:
        assert (ROOT / link).exists(), f"README links to a missing page: {link}"


def yaml_keys(path: Path) -> list[str]:
    """The leaf keys a group file sets (`a.b` for nested ones), without Hydra's `defaults`."""

    def walk(node, prefix=""):
        for key, value in node.items():
            if key == "defaults":
                continue
            if isinstance(value, dict):
                yield from walk(value, f"{prefix}{key}.")
            else:
                yield f"{prefix}{key}"

    return list(walk(yaml.safe_load(path.read_text()) or {}))


GROUP_PAGES = {
    "task": "task.md",
    "model": "model.md",
    "adaptation": "adaptation.md",
    "policy": "policy.md",
    "rollout": "rollout.md",
    "gate": "gate.md",
    "logger": "logger.md",
    "preset": "preset.md",
    "preset_model": "preset.md",
    "preset_adaptation": "preset.md",
    "preset_rollout": "preset.md",
}


@pytest.mark.skipif(
    not CONF.is_dir(), reason="the config tree is not at torchrl_cvae/pipeline/conf"
)
@pytest.mark.parametrize("group", sorted(GROUP_PAGES))
def test_config_pages_name_every_key(group):
    page = (DOCS / "config" / GROUP_PAGES[group]).read_text()
    files = sorted((CONF / group).glob("*.yaml"))
    assert files, f"no files in conf/{group}"
    for path in files:
        for key in yaml_keys(path):
            leaf = key.rsplit(".", 1)[-1]
            assert f"`{key}`" in page or f"`{leaf}`" in page, (
                f"docs/config/{GROUP_PAGES[group]} does not name {key} of conf/{group}/{path.name}"
            )


@pytest.mark.skipif(
    not CONF.is_dir(), reason="the config tree is not at torchrl_cvae/pipeline/conf"
)
def test_config_index_names_every_top_level_key():
    page = (DOCS / "config" / "index.md").read_text()
    root = yaml.safe_load((CONF / "cvae_mbpo.yaml").read_text())
    for key in root:
        if key not in ("defaults", "hydra"):
            assert f"`{key}`" in page, f"docs/config/index.md does not name {key}"


@pytest.mark.skipif(
    not CONF.is_dir(), reason="the config tree is not at torchrl_cvae/pipeline/conf"
)
def test_every_algorithm_has_a_page():
    listed = nav_pages(mkdocs_config()["nav"])
    for path in (CONF / "algorithm").glob("*.yaml"):
        assert f"algorithms/{path.stem}.md" in listed, f"no docs page for algorithm {path.stem}"


def test_docs_tools_are_pinned():
    pins = (ROOT / "requirements" / "constraints.txt").read_text().lower().splitlines()
    for tool in ("mkdocs", "mkdocs-material", "mkdocstrings", "mkdocstrings-python", "griffelib"):
        assert any(line.startswith(f"{tool}==") for line in pins), f"{tool} is not pinned"
    assert importlib.util.find_spec("mkdocstrings_handlers") is not None
