"""Regenerate the documentation's pages that come from elsewhere (the schema, the table's
column descriptions, the CHANGELOG, and the study pages' tables made from the study store
between ``<!-- study-store: STORE KIND -->`` and ``<!-- /study-store -->``):
``python docs/generate.py``."""

import re
from pathlib import Path

from granslip import config_text
from granslip.analysis import store
from granslip.protocol import record

HERE = Path(__file__).resolve().parent
BLOCK = re.compile(r"(<!-- study-store: (\S+) (\S+) -->\n)(.*?)(<!-- /study-store -->)", re.S)


def study_page(name: str):
    """The study page ``name`` with its study-store blocks made anew from
    ``docs/studies/data/STORE``."""
    def make() -> str:
        text = (HERE / name).read_text()
        return BLOCK.sub(lambda m: m[1] + "\n" + store.study_markdown(
            HERE / "studies" / "data" / m[2], m[3]) + "\n" + m[5], text)
    return make


PAGES = {
    "reference/config.md": config_text.reference_markdown,
    "reference/columns.md": record.columns_markdown,
    "changelog.md": lambda: (HERE.parent / "CHANGELOG.md").read_text(),
    **{f"studies/{p.name}": study_page(f"studies/{p.name}")
       for p in sorted((HERE / "studies").glob("*.md")) if BLOCK.search(p.read_text())},
}

if __name__ == "__main__":
    for name, make in PAGES.items():
        (HERE / name).write_text(make())
        print(f"wrote docs/{name}")
