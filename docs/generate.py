"""Regenerate the documentation's pages that come from elsewhere (the schema, the table's
column descriptions, the CHANGELOG): ``python docs/generate.py``."""

from pathlib import Path

from granslip import config_text
from granslip.protocol import record

HERE = Path(__file__).resolve().parent
PAGES = {
    "reference/config.md": config_text.reference_markdown,
    "reference/columns.md": record.columns_markdown,
    "changelog.md": lambda: (HERE.parent / "CHANGELOG.md").read_text(),
}

if __name__ == "__main__":
    for name, make in PAGES.items():
        (HERE / name).write_text(make())
        print(f"wrote docs/{name}")
