"""The README's parameter tables and the shipped YAML files agree with the code."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import yaml
from hb_experiments.step_load import config_files

ROOT = Path(__file__).resolve().parent.parent


def _tables_module():
    spec = importlib.util.spec_from_file_location("update_readme_tables", ROOT / "scripts/update_readme_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_parameter_tables_are_generated_from_the_code():
    tables = _tables_module()
    text = (ROOT / "README.md").read_text()
    assert all(f"<!-- params:{node} -->" in text for node in tables.TABLES)
    assert tables.render(text) == text, "run: python scripts/update_readme_tables.py"


HARDWARE_YAML = ROOT / "src/hb_bringup/config/hardware.yaml"


@pytest.mark.parametrize("path", config_files() + [HARDWARE_YAML], ids=lambda p: p.name)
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


def test_docs_controller_comparison_is_generated_from_the_code():
    from hb_experiments.comparison import DESIGNS, csv_text, markdown, robustness_of, run_comparison
    results = run_comparison([])
    assert (ROOT / "docs/controller_comparison.md").read_text() == markdown(results, robustness_of([], DESIGNS)), (
        "run: ros2 run hb_experiments compare_controllers --out docs")
    assert (ROOT / "docs/controller_comparison.csv").read_text() == csv_text(results)


def test_docs_robustness_study_is_current_with_the_code():
    """docs/robustness.md (1,000 plants per design, too long to rerun here) carries the fingerprint of
    the code its figures come from; any change to that code asks for it to be regenerated."""
    from hb_experiments.robustness import fingerprint
    text = (ROOT / "docs/robustness.md").read_text()
    assert f"Code fingerprint `{fingerprint()}`" in text, "run: ros2 run hb_experiments robustness --all --out docs"
    assert "| `robust` | 1 |" in text and text.count("| yes |") >= 1
