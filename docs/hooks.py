"""mkdocs hooks: the config reference generated from the pydantic schemas at build time (so it cannot
drift from the code), the committed benchmark tables of ``results/`` as pages, and the pictures of
``results/`` and ``results/screens`` copied into the site."""

from __future__ import annotations

import re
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


TABLES = {  # the committed benchmark tables, shown as pages benchmarks/<name>/ of the site
    **{p.stem: p for p in sorted((ROOT / "results").glob("*.md"))},
    "paper": ROOT / "results" / "paper" / "README.md",
    "before_after": ROOT / "results" / "before_after" / "before_after.md",
    "gap_mustard4_n3000": ROOT / "results" / "gap_mustard4_n3000" / "README.md",
}


def pictures() -> dict[str, Path]:
    """The pictures the pages show, by their name under ``img/``: the interactive views' screenshots
    (``results/screens``, less the screenshots of this site), the benchmarks' plots (``results/*.png``) and
    the largest search's anytime gap plot."""
    pngs = {p.name: p for p in sorted((ROOT / "results" / "screens").glob("*.png")) if not p.name.startswith("docs_")}
    pngs.update({p.name: p for p in sorted((ROOT / "results").glob("*.png"))})
    pngs["gap_mustard4_n3000.png"] = ROOT / "results" / "gap_mustard4_n3000" / "gap.png"
    return pngs


def table_page(path: Path) -> str:
    """A committed table as a page: its pictures point into ``img/``, and a line says which file it is."""
    text = re.sub(r"\]\(([\w.-]+\.png)\)", r"](../img/\1)", path.read_text())
    # ``vertices[0][0]`` outside code would be a reference link to mkdocs-autorefs: escape the brackets
    parts = text.split("`")
    parts[::2] = [re.sub(r"\[([\w-]*)\]\[([\w-]*)\]", r"\\[\1\\]\\[\2\\]", p) for p in parts[::2]]
    text = "`".join(parts)
    return text + f"\n\n---\n*The committed file `{path.relative_to(ROOT)}`; the [benchmarks](../benchmarks.md) page " \
                  "names the command that writes it.*\n"


def on_files(files, config):
    files.append(File.generated(config, "config.md", content=config_reference()))
    for name, png in pictures().items():
        files.append(File.generated(config, f"img/{name}", content=png.read_bytes()))
    for name, path in TABLES.items():
        files.append(File.generated(config, f"benchmarks/{name}.md", content=table_page(path)))
    return files
