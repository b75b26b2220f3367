"""Reading user input files (TOML) and turning validation failures into InputError."""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from drapesim.errors import InputError

ModelT = TypeVar("ModelT", bound=BaseModel)


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed file raises InputError."""
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder (expected a TOML file)", path=path)
    if not path.is_file():
        raise InputError("file not found (expected a TOML file)", path=path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML ({exc})", path=path) from None
    except UnicodeDecodeError:
        raise InputError("not a text file (expected UTF-8 TOML)", path=path) from None


def _model_in(annotation: Any) -> Any:
    """The pydantic model inside an annotation such as ``Model | None`` or ``list[Model]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _field_names(model: type[BaseModel], loc: tuple) -> list[str]:
    """Valid field names of the (nested) model at ``loc``, for suggestions."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        if fields is None or part not in fields:
            return []
        current = _model_in(fields[part].annotation)
    fields = getattr(current, "model_fields", None)
    return list(fields) if fields else []


def _loc_text(loc: tuple) -> str:
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text or "(top level)"


def format_validation_error(exc: ValidationError, model: type[BaseModel]) -> tuple[str, str]:
    """(field, message) of the first validation error, in words a user reads."""
    # an unknown key usually explains the "missing" error beside it (a misspelt name):
    # report it first
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = tuple(first["loc"])
    field = _loc_text(loc)
    kind = first["type"]
    if kind == "extra_forbidden":
        valid = _field_names(model, tuple(loc[:-1]))
        close = difflib.get_close_matches(str(loc[-1]), valid, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else (
            f"; valid keys: {', '.join(valid)}" if valid else "")
        message = f"unknown key{hint}"
    elif kind == "missing":
        message = "missing (required)"
    elif kind == "value_error" and isinstance(first.get("input"), dict):
        # a check across fields (a model validator): its message names the fields and
        # values; "(got a table)" would say nothing
        message = first["msg"].removeprefix("Value error, ")
    else:
        given = first.get("input")
        shown = repr(given) if not isinstance(given, dict) else "a table"
        if len(shown) > 60:
            shown = shown[:57] + "..."
        message = f"{first['msg']} (got {shown})"
    if len(errors) > 1:
        message += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
    return field, message


def validate(model: type[ModelT], data: dict[str, Any], path: Path | None) -> ModelT:
    """Validate ``data`` against a pydantic model; failures raise one-line InputError."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        field, message = format_validation_error(exc, model)
        # a check across fields names them in its message: no "(top level)" field
        raise InputError(message, path=path,
                         field=None if field == "(top level)" else field) from None
