"""Every config field of every job kind carries a human-readable description, which ``rexfs schema JOB``
prints (the JSON Schema of :func:`rexfs.config.common.json_schema`)."""

import json

import pytest

from rexfs.cli import main, schemas
from rexfs.config.common import json_schema


def undescribed(schema: dict) -> list[str]:
    """The dotted names (``Model.field``) of every property in ``schema`` (its ``$defs`` included) without a
    non-empty description."""
    found = []

    def walk(node, where: str):
        if isinstance(node, list):
            for i, item in enumerate(node):
                walk(item, f"{where}[{i}]")
            return
        if not isinstance(node, dict):
            return
        properties = node.get("properties")
        if isinstance(properties, dict):
            owner = node.get("title", where)
            for name, prop in properties.items():
                text = prop.get("description") if isinstance(prop, dict) else None
                if not (isinstance(text, str) and text.strip()):
                    found.append(f"{owner}.{name}")
        for key, value in node.items():
            walk(value, f"{where}.{key}" if where else key)

    walk(schema, "")
    return sorted(set(found))


@pytest.mark.parametrize("job", sorted(schemas()))
def test_every_field_of_every_job_kind_has_a_description(job):
    schema = json_schema(schemas()[job])
    assert schema.get("properties"), f"{job}: the schema has no properties"
    missing = undescribed(schema)
    assert not missing, f"{job}: fields without a description: {', '.join(missing)}"


def test_the_check_finds_a_field_without_a_description():
    from pydantic import Field

    from rexfs.config.common import Number, Section, table

    class Inner(Section):
        described: Number = Field(1.0, description="a described field")
        bare: Number = 2.0

    class Outer(Section):
        inner: Inner = table("a described table")
        plain: Number = 0.0

    assert undescribed(json_schema(Outer)) == ["Inner.bare", "Outer.plain"]


def test_rexfs_schema_grasp_prints_the_descriptions(capsys):
    assert main(["schema", "grasp"]) == 0
    out = capsys.readouterr().out
    schema = json.loads(out)
    assert "sequential-SDP iterations per attempt of each reachability BMI" in out
    assert schema["$defs"]["GraspSection"]["properties"]["fingers"]["description"] == (
        "the number of fingers: the contacts chosen among the candidates")
    assert undescribed(schema) == []
