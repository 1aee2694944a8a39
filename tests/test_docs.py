"""The generated docs (parameters, comparison) and the shipped YAML files agree with the code."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
import yaml
from hb_bringup.config_files import step_load_files

ROOT = Path(__file__).resolve().parent.parent


def _tables_module():
    spec = importlib.util.spec_from_file_location("update_param_docs", ROOT / "scripts/update_param_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_parameter_doc_is_generated_from_the_code():
    tables = _tables_module()
    text = (ROOT / "docs/parameters.md").read_text()
    assert all(f"\n## {node}\n" in text for node in tables.TABLES)
    assert tables.render() == text, "run: python scripts/update_param_docs.py"


HARDWARE_YAML = ROOT / "src/hb_bringup/config/hardware.yaml"


@pytest.mark.parametrize("path", step_load_files() + [HARDWARE_YAML], ids=lambda p: p.name)
def test_yaml_names_only_declared_parameters_with_allowed_values(path):
    tables = _tables_module().TABLES
    doc = yaml.safe_load(path.read_text())
    for section, body in doc.items():
        nodes = list(tables) if section == "/**" else [section.lstrip("/")]
        for name, value in body["ros__parameters"].items():
            specs = [s for node in nodes for s in tables[node] if s.name == name]
            if section == "/**":
                assert specs, f"{path.name}: /** sets {name}, which no node declares"
            else:
                assert specs, f"{path.name}: {section} sets undeclared parameter {name}"
            for s in specs:
                s.check(value)


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _anchors(markdown: str) -> set[str]:
    """GitHub's heading anchors (lower case, punctuation dropped, spaces to hyphens) and explicit ``<a id>``s."""
    out = set(re.findall(r'<a id="([^"]+)"', markdown))
    for line in markdown.splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", title)))
    return out


@pytest.mark.parametrize("doc", [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))], ids=lambda p: p.name)
def test_every_relative_link_of_the_docs_resolves(doc):
    for target in LINK.findall(doc.read_text()):
        if re.match(r"[a-z]+:", target):
            continue                                    # http(s), mailto: not checked here
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        assert dest.exists(), f"{doc.name}: link to {target}: no {dest}"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest.read_text()), f"{doc.name}: link to {target}: no heading #{anchor}"
