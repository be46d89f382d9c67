"""The documentation that comes from the code is current, and the front door stays short."""

import importlib.util
import re
from pathlib import Path

import pytest

from granslip import config, config_text
from granslip.protocol.record import CLUSTER_COLUMNS, CLUSTER_DOCS, COLUMN_DOCS, COLUMNS

ROOT = Path(__file__).resolve().parents[1]


def generator():
    spec = importlib.util.spec_from_file_location("generate", ROOT / "docs" / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_generated_pages_are_current():
    for name, make in generator().PAGES.items():
        assert (ROOT / "docs" / name).read_text() == make(), \
            f"docs/{name} is stale: run python docs/generate.py"


def test_every_column_and_key_is_described():
    assert set(COLUMN_DOCS) == set(COLUMNS) and set(CLUSTER_DOCS) == set(CLUSTER_COLUMNS)
    reference = (ROOT / "docs" / "reference" / "config.md").read_text()
    for name, field in config.Config.model_fields.items():
        model = field.annotation
        keys = model.model_fields if isinstance(model, type) and issubclass(
            model, config.BaseModel) else {name: field}
        for key, f in keys.items():
            assert f.description, f"{name}.{key} has no description in the schema"
            assert f"| `{key}` |" in reference


def test_the_printed_config_carries_the_schema_s_descriptions():
    text = config_text.preset_text("quick")
    dt_fraction = config.Relax.model_fields["dt_fraction"].description
    assert " ".join(dt_fraction.split()[:6]) in " ".join(text.split())
    assert reference_of("relax.dt_fraction") == dt_fraction


def reference_of(dotted: str) -> str:
    section, key = dotted.split(".")
    text = (ROOT / "docs" / "reference" / "config.md").read_text()
    part = text.split(f"## [{section}]")[1].split("\n## ")[0]
    row = next(line for line in part.splitlines() if line.startswith(f"| `{key}` |"))
    return row.split(" | ")[2].rstrip(" |").replace("\\|", "|")


def test_the_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    for page in re.findall(r"\]\((docs/[^)]+)\)", text):
        assert (ROOT / page).exists(), page
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in re.findall(r":\s+([\w/-]+\.md)", nav):
        assert (ROOT / "docs" / page).exists(), page


def test_the_study_store_keeps_its_budget_and_its_files_read():
    """docs/studies/data: at most 20 MB a study and 100 MB in all; every point a store file
    of this version's format whose config the config accepts."""
    from granslip.analysis.store import read_point

    data = ROOT / "docs" / "studies" / "data"
    sizes = {d.name: sum(p.stat().st_size for p in d.rglob("*") if p.is_file())
             for d in data.iterdir() if d.is_dir()} if data.exists() else {}
    assert all(size <= 20e6 for size in sizes.values()), sizes
    assert sum(sizes.values()) <= 100e6
    for path in data.rglob("*.json.gz"):
        point = read_point(path)
        assert point["point"] == path.name.removesuffix(".json.gz")
        config.from_dict(point["config"], str(path))

