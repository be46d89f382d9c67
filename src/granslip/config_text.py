"""The schema written out for people: a preset as a full, commented config file (``granslip
config``) and the documentation's config reference. Both are generated from the field
descriptions of `granslip.config` (the one place a key is described)."""

from __future__ import annotations

import textwrap

import tomli_w
from pydantic import BaseModel

from granslip.config import Config, preset, preset_source


def preset_text(name: str) -> str:
    """The preset as a full, commented config file (what ``granslip config`` prints): its
    values, every key, and each key's meaning from the schema (the one place it is
    written). Unset keys are shown commented out."""
    raw = preset_source(name)
    header = []
    for line in raw.splitlines():
        if not line.startswith("#"):
            break
        header.append(line)
    data = preset(name).model_dump(mode="json")
    out = header + [""]
    sections = [(k, v) for k, v in data.items() if isinstance(v, dict)]
    for key, value in data.items():
        if not isinstance(value, dict):
            out += _key_lines(key, value, Config.model_fields[key])
    for section, values in sections:
        model = Config.model_fields[section].annotation
        out += ["", f"[{section}]"]
        for key, value in values.items():
            out += _key_lines(key, value, model.model_fields[key])
    return "\n".join(out) + "\n"


def _key_lines(key: str, value, field) -> list[str]:
    text = field.description or ""
    if value is None:
        return [f"# {key} =   # {'' if text.startswith('unset') else 'unset; '}{text}"]
    if isinstance(value, list):
        items = ", ".join(tomli_w.dumps({"v": v}).strip()[4:] for v in value)
        line = f"{key} = [{items}]"
    else:
        line = tomli_w.dumps({key: value}).strip()
    if len(line) + len(text) + 4 <= 96:
        return [f"{line}  # {text}" if text else line]
    return [f"# {c}" for c in textwrap.wrap(text, 92)] + [line]


def _default_text(field) -> str:
    value = field.get_default(call_default_factory=True)
    if isinstance(value, BaseModel):
        return ""
    if value is None:
        return "unset"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if not isinstance(value, tuple) else repr(list(value))


def reference_markdown() -> str:
    """The config reference of the documentation (``docs/reference/config.md``), generated
    from the schema: every key with its default and its description, section by section."""
    out = ["# Config reference", "",
           "Every key of a run's config file, with its default and meaning, generated from "
           "the schema (`granslip.config`; `python docs/generate.py` regenerates this page; "
           "a test checks it is current). "
           "`granslip config --preset NAME` prints a full config with these keys.", ""]
    sections = []
    top = []
    for name, field in Config.model_fields.items():
        kind = field.annotation
        if isinstance(kind, type) and issubclass(kind, BaseModel):
            sections.append((name, kind))
        else:
            top.append((name, field))

    def rows(items):
        lines = ["| key | default | meaning |", "| --- | --- | --- |"]
        for key, field in items:
            text = (field.description or "").replace("|", "\\|")
            lines.append(f"| `{key}` | `{_default_text(field)}` | {text} |")
        return lines

    out += ["## Top level", ""] + rows(top) + [""]
    for name, model in sections:
        doc = (model.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        out += [f"## [{name}]", ""] + ([doc, ""] if doc else [])
        out += rows(model.model_fields.items()) + [""]
    return "\n".join(out)

