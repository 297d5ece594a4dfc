"""docs/config-reference.md is what the programs' field tables say (regenerated, compared), and the
tables cover the keys the shipped files use."""
import yaml

from reflex_tools import config_reference
from reflex_tools.paths import REPO


def test_reference_is_up_to_date(need_services):
    text = config_reference.generate()
    assert config_reference.DOC.read_text() == text, \
        "docs/config-reference.md is out of date: python -m reflex_tools.config_reference --write"


def _keys(node, prefix=""):
    for k, v in node.items():
        if isinstance(v, dict) and k != "thresholds":
            yield from _keys(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}"


def test_every_shipped_key_is_in_the_reference(need_services):
    text = config_reference.generate()
    files = sorted((REPO / "config" / "scenarios").glob("*.yaml")) + [
        REPO / "config" / n for n in ("estimator.yaml", "estimator_paper.yaml", "detector.yaml", "safety.yaml")]
    for f in files:
        for k in _keys(yaml.safe_load(f.read_text())):
            assert f"| `{k}` |" in text, (f.name, k)
