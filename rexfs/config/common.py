"""What every config schema shares: reading a TOML file, the field types, validating a document
against its pydantic model, and reporting every problem at once.

A job kind's config is a tree of :class:`Section` models (unknown keys are errors). :func:`validate`
checks a document against it in one pass and raises one :class:`~rexfs.errors.InputError` listing
every problem, one line each, ``file: field.dotted.path: message``: the numbers that are not finite
or too large (:func:`rexfs.validate.document_number_problems`), then every structural error (unknown
key, wrong type, value out of range; a rule between fields of one section once they are valid). The
checks that need a validated value (a file to read, the dimension of the candidates) run after it,
collected by a :class:`Problems` and reported together. :func:`json_schema` is the model as JSON
Schema (TOML terms: an optional key is one left out, never null), which ``rexfs schema JOB`` prints.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, TypeVar, get_args

import numpy as np
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationError
from pydantic_core import InitErrorDetails, PydanticCustomError

from ..errors import InputError
from ..io import check_depth
from ..validate import MAX_CONE_EDGES, MIN_CONE_EDGES, check_cone_edges, document_number_problems

M = TypeVar("M", bound=BaseModel)

# ``[sampling] count`` of a run: its set-up (the search's cluster tree, the run folder's candidate file read
# back for the digest) costs ~25 us and ~4 kB per candidate before ``--timeout`` can act: 1,000,000 took
# 40 s and 3.2 GB with --timeout 20. Refused up front above this (rexfs.validate.MAX_CANDIDATES bounds the
# other ways of asking for candidates).
MAX_SAMPLED_COUNT = 100_000


PATH_FIELDS = (("candidates", "file"), ("object", "file"), ("robot", "urdf"))  # a config's file fields


def resolve_paths(document: dict, base_dir: Path) -> dict:
    """A copy of ``document`` whose file fields (:data:`PATH_FIELDS`, and the meshes of
    ``[scene] obstacles``) are absolute, against ``base_dir`` (so a run folder's config.toml stands alone)."""
    doc = copy.deepcopy(document)
    for section, key in PATH_FIELDS:
        table = doc.get(section)
        if isinstance(table, dict) and isinstance(table.get(key), str):
            table[key] = str((base_dir / table[key]).resolve())
    scene = doc.get("scene")
    for o in (scene.get("obstacles") if isinstance(scene, dict) else None) or ():
        if isinstance(o, dict) and isinstance(o.get("mesh"), str):
            o["mesh"] = str((base_dir / o["mesh"]).resolve())
    return doc


class Section(BaseModel):
    """A table of a config file: its keys are the fields; any other key is an error."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def table(description: str | None = None):
    """The field of a section that may be left out (then its defaults); ``description``: what the
    schema says of it."""
    return Field(default={}, validate_default=True, description=description)


def default_name(source: str, name: str | None) -> str:
    """The name of a run whose document has none: ``name``, else the stem of ``source``."""
    return Path(source).stem if name is None else name


def problem(message: str) -> PydanticCustomError:
    """The error a field's validator raises."""
    return PydanticCustomError("rexfs", "{message}", {"message": message})


def refuse(found: list[tuple[str, str]]) -> None:
    """In a section's validator (rules between its fields): raise every ``(field, message)`` of ``found``."""
    if found:
        raise ValidationError.from_exception_data(
            "rules", [InitErrorDetails(type=problem(msg), loc=(field,), input=None) for field, msg in found])


def _checked(check: Callable) -> Callable:
    """A pydantic validator from a check that raises InputError (its message is the problem's)."""
    def validator(value):
        try:
            check(value)
        except InputError as e:
            raise problem(e.detail) from None
        return value
    return validator


# --------------------------------------------------------------------------------------------------
# field types: TOML values with the messages of a hand-written reader (``must be a number, got 'x'``)


def _number(v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise problem(f"must be a number, got {v!r}")
    return float(v)


def _integer(v):
    v = _number(v)
    if not v.is_integer():
        raise problem(f"must be an integer, got {v!r}")
    return int(v)


def _typed(kind: type, what: str):
    def check(v):
        if not isinstance(v, kind):
            raise problem(f"must be {what}, got {v!r}")
        return v
    return check


Number = Annotated[float, BeforeValidator(_number)]
Integer = Annotated[int, BeforeValidator(_integer)]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
PositiveInt = Annotated[Integer, Field(gt=0)]
NonNegativeInt = Annotated[Integer, Field(ge=0)]
Share = Annotated[Number, Field(ge=0, le=1)]
Boolean = Annotated[bool, BeforeValidator(_typed(bool, "true or false"))]
String = Annotated[str, BeforeValidator(_typed(str, "a string"))]


def choice(*values: str):
    """One of the strings ``values`` (``must be one of a, b, got 'c'``)."""
    return Annotated[Literal[values], BeforeValidator(_one_of(lambda: values))]


def choice_of(values: Callable[[], tuple[str, ...]]):
    """One of the strings ``values()``: a registry asked only when a value is checked or a schema
    written (importing it would slow every start of the CLI)."""
    enum = _later(lambda: {"enum": list(values())})
    return Annotated[str, BeforeValidator(_one_of(values)), Field(json_schema_extra=enum)]


def _one_of(values: Callable[[], tuple[str, ...]]):
    def check(v):
        if not isinstance(v, str):
            raise problem(f"must be a string, got {v!r}")
        if v not in values():
            raise problem(f"must be one of {', '.join(values())}, got {v!r}")
        return v
    return check


def _later(schema: Callable[[], dict]):
    """A ``json_schema_extra`` adding what ``schema()`` gives when the schema is written."""
    return lambda js: js.update(schema())


def checked(kind, check: Callable, schema: dict | Callable[[], dict] | None = None):
    """``kind`` further checked by ``check`` (a function of :mod:`rexfs.validate` raising InputError);
    ``schema``: what JSON Schema says of it (``{"minimum": 3}``, or a function giving it)."""
    extra = _later(schema) if callable(schema) else schema
    return Annotated[kind, AfterValidator(_checked(check)), Field(json_schema_extra=extra)]


def _array(ndim: int, width: int | None):
    """A check of a vector (``ndim`` 1) or a list of vectors (2) of ``width`` numbers (None: any)."""
    def check(v):
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise problem("must be an array of numbers") from None
        if ndim == 2 and a.ndim == 1 and width in (None, a.size):
            a = a[None, :]  # one vector alone: a list of one
        if a.ndim != ndim:
            raise problem(f"must be a {'list of vectors' if ndim == 2 else 'vector'}, got shape {a.shape}")
        if width is not None and a.shape[-1] != width:
            raise problem(f"must have {width} components per entry, got {a.shape[-1]}")
        if a.size == 0:
            raise problem("must not be empty")
        return a.tolist()
    return check


def vector(width: int | None = None):
    """A list of ``width`` numbers (any length when None; never empty)."""
    bounds = {} if width is None else {"min_length": width, "max_length": width}
    return Annotated[list[float], BeforeValidator(_array(1, width)), Field(**bounds)]


def vectors(width: int | None = None):
    """A list of vectors of ``width`` numbers each (one vector alone counts as a list of one)."""
    item = list[float] if width is None else Annotated[list[float], Field(min_length=width, max_length=width)]
    return Annotated[list[item], BeforeValidator(_array(2, width)), Field(min_length=1)]


def _positive_or_vector(v):
    if isinstance(v, list):
        return _array(1, None)(v)
    if _number(v) <= 0:
        raise problem(f"must be > 0, got {v!r}")
    return float(v)


PositiveOrVector = Annotated[float | list[float], BeforeValidator(_positive_or_vector)]  # a radius or extents


ConeEdges = checked(Integer, check_cone_edges, {"minimum": MIN_CONE_EDGES, "maximum": MAX_CONE_EDGES})  # L


class OutputSection(Section):
    """What is written besides result.json."""

    plot: Boolean = Field(True, description="draw the run's plots (png) and, where its job has one, the "
                          "interactive view")


# --------------------------------------------------------------------------------------------------
# validation and its report


_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def _dotted(loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _model_at(model, loc):
    """The section model at ``loc`` of ``model`` (None when it is not one)."""
    for part in loc:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            return None
        model = next((a for a in (field.annotation, *get_args(field.annotation))
                      if isinstance(a, type) and issubclass(a, BaseModel)), None)
        if model is None:
            return None
    return model


def _value_at(doc, loc):
    for part in loc:
        try:
            doc = doc[part]
        except (KeyError, IndexError, TypeError):
            return None
    return doc


def _message(err: dict, model, doc) -> str:
    kind, loc, ctx = err["type"], err["loc"], err.get("ctx") or {}
    if kind == "rexfs":
        return ctx["message"]
    if kind == "extra_forbidden":
        section = _model_at(model, loc[:-1])
        return f"unknown key (allowed: {', '.join(sorted(section.model_fields)) if section else 'none'})"
    if kind == "missing":
        return "required"
    if kind in _BOUNDS:
        bound = next(iter(ctx.values()))
        return f"must be {_BOUNDS[kind]} {bound}, got {_value_at(doc, loc)!r}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return "must be a table"
    if kind == "list_type":
        return f"must be a list, got {_value_at(doc, loc)!r}"
    if kind == "too_short":
        n = ctx.get("min_length", 1)
        return "must not be empty" if n == 1 else f"must have at least {n} entries"
    msg = err["msg"]
    return msg[:1].lower() + msg[1:]


def _overlaps(a: str | None, b: str | None) -> bool:
    """Whether two dotted fields are one, or one holds the other."""
    a, b = a or "", b or ""
    return a == b or a.startswith(b + ".") or a.startswith(b + "[") or b.startswith(a + ".") or b.startswith(a + "[")


def validate(model: type[M], doc: dict, source: str) -> M:
    """``doc`` as ``model``, or one InputError listing every problem (see the module docstring);
    one problem per field: a number refused as not finite is not also of the wrong type."""
    found = document_number_problems(doc, source)
    found += _sampling_problems(model, doc, source)
    try:
        value = model.model_validate(doc)
    except ValidationError as e:
        value = None
        for err in e.errors():
            field = _dotted(err["loc"]) or None
            if not any(_overlaps(field, p.field) for p in found):
                found.append(InputError(_message(err, model, doc), source=source, field=field))
    if found:
        raise InputError.every(found)
    return value


def _sampling_problems(model, doc, source: str) -> list[InputError]:
    """``sampling.count`` above :data:`MAX_SAMPLED_COUNT`, for a model with a ``[sampling]`` table."""
    table_ = doc.get("sampling") if isinstance(doc, dict) else None
    if "sampling" not in model.model_fields or not isinstance(table_, dict):
        return []
    count = table_.get("count")
    if isinstance(count, bool) or not isinstance(count, (int, float)) or not count > MAX_SAMPLED_COUNT:
        return []
    if isinstance(count, float) and not np.isfinite(count):
        return []  # document_number_problems reports it
    return [InputError(f"must be <= {MAX_SAMPLED_COUNT:,}, got {count:,.0f}: a run's set-up costs ~25 us and ~4 kB "
                       "per candidate before --timeout can act", source=source, field="sampling.count")]


class Problems:
    """The problems found in a validated document by the checks that need its values (files read,
    objects built), collected to be reported at once (:meth:`report`)."""

    def __init__(self, source: str):
        self.source = source
        self.found: list[InputError] = []

    def add(self, field: str | None, message: str) -> None:
        self.found.append(InputError(message, source=self.source, field=field))

    def attempt(self, fn: Callable, *args, **kwargs):
        """``fn(*args, **kwargs)``, or None when it raised an InputError (recorded, naming this file
        when it names none)."""
        try:
            return fn(*args, **kwargs)
        except InputError as e:
            self.found.append(e.located(self.source))
            return None

    def report(self) -> None:
        """Raise every problem found, if any, as one InputError."""
        if self.found:
            raise InputError.every(self.found)


def json_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``model`` as JSON Schema in TOML terms: an optional key is one left out (no ``null``), bounds
    as ``minimum`` / ``exclusiveMinimum`` ..."""
    names = {"gt": "exclusiveMinimum", "ge": "minimum", "lt": "exclusiveMaximum", "le": "maximum"}

    def toml(node):
        if isinstance(node, list):
            return [toml(x) for x in node]
        if not isinstance(node, dict):
            return node
        node = {names.get(k, k): toml(v) for k, v in node.items()}
        if "anyOf" in node:  # X | None: the key left out
            some = [s for s in node["anyOf"] if s != {"type": "null"}]
            node = {k: v for k, v in node.items() if k != "anyOf"} | (some[0] if len(some) == 1 else {"anyOf": some})
        if node.get("default", 0) is None:
            del node["default"]
        return node

    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **toml(model.model_json_schema())}


# --------------------------------------------------------------------------------------------------
# files


def read_toml(path) -> dict:
    """A TOML file's document; a missing, non-UTF-8 or malformed file is an InputError naming it (its
    values are checked by its schema, :func:`validate`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("config file not found" if not path.is_dir() else "is a folder, not a config file",
                         source=str(path))
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read: {e.strerror or e}", source=str(path)) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); TOML files must be "
                         "UTF-8", source=str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"invalid TOML: {e}", source=str(path)) from None
    except RecursionError:
        raise InputError("invalid TOML: nested too deeply", source=str(path)) from None
    check_depth(data, str(path))  # dotted table names nest deeply without deep recursion in the parser; a walk would
    return data
