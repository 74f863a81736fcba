"""mkdocs hooks: the config reference generated from the pydantic schemas at build time (so it cannot
drift from the code), and the pictures of results/screens copied into the site."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]


def _type(spec: dict) -> str:
    if "type" in spec:
        return spec["type"] if isinstance(spec["type"], str) else " | ".join(spec["type"])
    if "enum" in spec:
        return " | ".join(f"`{v}`" for v in spec["enum"])
    if "anyOf" in spec:
        return " | ".join(_type(s) for s in spec["anyOf"])
    if "$ref" in spec:
        return spec["$ref"].rsplit("/", 1)[-1]
    return "any"


def _default(field: dict, required: bool) -> str:
    if "default" not in field:
        return "required" if required else "-"
    return "-" if field["default"] is None else f"`{_cell(field['default'])}`"


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def config_reference() -> str:
    """Markdown tables of every job kind's config sections and fields, from ``rexfs.cli.schemas()``."""
    from rexfs.cli import schemas
    from rexfs.config.common import json_schema

    out = ["# Config reference", "",
           "Generated from the pydantic models of `rexfs/config/` when the site is built (`rexfs schema JOB` "
           "prints the same as JSON Schema). Units: m, rad or deg as named, N, s.", ""]
    for job, model in schemas().items():
        schema = json_schema(model)
        defs = schema.get("$defs", {})
        out += [f"## `{job}`", "", _cell(schema.get("description", "")), ""]
        for name, spec in schema.get("properties", {}).items():
            ref = spec.get("$ref") or next((s.get("$ref") for s in spec.get("anyOf", []) if "$ref" in s), None)
            if ref is None:
                continue
            section = defs[ref.rsplit("/", 1)[-1]]
            out += [f"### `[{name}]`", "", _cell(section.get("description", "")), "",
                    "| key | type | default | meaning |", "|---|---|---|---|"]
            for key, field in section.get("properties", {}).items():
                out.append(f"| `{key}` | {_cell(_type(field))} | {_default(field, key in section.get('required', ()))} | "
                           f"{_cell(field.get('description', ''))} |")
            out.append("")
        top = [(k, v) for k, v in schema.get("properties", {}).items()
               if "$ref" not in v and not any("$ref" in s for s in v.get("anyOf", []))]
        if top:
            out += ["### top level", "", "| key | type | default | meaning |", "|---|---|---|---|"]
            out += [f"| `{k}` | {_cell(_type(v))} | {_default(v, k in schema.get('required', ()))} | "
                    f"{_cell(v.get('description', ''))} |" for k, v in top]
            out.append("")
    return "\n".join(out)


def on_files(files, config):
    files.append(File.generated(config, "config.md", content=config_reference()))
    for png in sorted((ROOT / "results" / "screens").glob("*.png")):
        files.append(File.generated(config, f"img/{png.name}", content=png.read_bytes()))
    return files


def readme_section(heading: str) -> str:
    """The README's section under ``heading`` (its full heading line, e.g. ``## Units``), up to the next
    heading of the same or a higher level: the README stays the one source of these pages' text."""
    lines = (ROOT / "README.md").read_text().splitlines()
    level = len(heading) - len(heading.lstrip("#"))
    try:
        start = lines.index(heading)
    except ValueError:
        raise ValueError(f"docs: README.md has no heading {heading!r}") from None
    end = next((k for k in range(start + 1, len(lines)) if lines[k].startswith("#")
                and len(lines[k]) - len(lines[k].lstrip("#")) <= level and not lines[k - 1].startswith("```")
                and _outside_code(lines, k)), len(lines))
    return "\n".join(lines[start:end])


def _outside_code(lines, k) -> bool:
    return sum(line.startswith("```") for line in lines[:k]) % 2 == 0


def on_page_markdown(markdown, page, config, files):
    """``<!-- README: ## Heading -->`` becomes that README section; the README's pictures point into the site."""
    out = []
    for line in markdown.splitlines():
        if line.startswith("<!-- README: ") and line.endswith("-->"):
            out.append(readme_section(line[len("<!-- README: "):-3].strip()))
        else:
            out.append(line)
    depth = page.file.src_uri.count("/")
    return "\n".join(out).replace("](results/screens/", "](" + "../" * depth + "img/")
