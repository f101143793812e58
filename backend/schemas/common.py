"""Shared schema pieces: the base of request bodies (unknown fields refused), pagination envelope,
messages; the text and number field types live in ``backend.core.fields`` (re-exported here)."""

from __future__ import annotations

import types
from typing import Annotated, Any, Generic, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel, ConfigDict, TypeAdapter
from typing_extensions import TypedDict

from backend.core.fields import (  # noqa: F401  (re-exported)
    LINE_PATTERN,
    TEXT_PATTERN,
    Line,
    MultilineText,
    NumbersNotBooleans,
    forbidden_character,
)

T = TypeVar("T")


class RequestModel(BaseModel):
    """Base of every request body: an unknown field is a 422 naming it (a misspelt ``"mrn"`` is
    refused, not silently dropped)."""

    model_config = ConfigDict(extra="forbid")


class Page(BaseModel, Generic[T]):
    """A page of a list. ``next_cursor`` is opaque; pass it back as ``cursor`` for the next page."""

    data: list[T]
    count: int
    next_cursor: str | None = None


class Message(BaseModel):
    detail: str


class ORMModel(BaseModel):
    """Base of every response model read from a row. Every field is always in the response, so the
    spec marks a field with a default as required too (the generated client then needs no guess)."""

    model_config = ConfigDict(from_attributes=True, json_schema_serialization_defaults_required=True)


def stored_page(model: type[BaseModel]) -> TypeAdapter:
    """The serialiser of a ``Page[model]`` whose items are rows read back from the database: dicts of
    ``model``'s fields, in its order (the JSON's order), given to ``dump_json`` as they are. Each field is
    serialised by its bare type, as ``model`` does it (the same JSON), without validating the rows again:
    their checks (ranges, text rules) ran when the data was written, and re-running them in Python, or
    even pydantic's type checks alone, cost as much as serialising the page."""
    row = TypedDict(f"{model.__name__}Stored",  # type: ignore[misc]
                    {name: _bare(field.annotation) for name, field in model.model_fields.items()})
    return TypeAdapter(TypedDict(f"{model.__name__}StoredPage",  # type: ignore[misc]
                                 {"data": list[row], "count": int, "next_cursor": str | None}))


def _bare(annotation: Any) -> Any:
    if get_origin(annotation) is Annotated:
        return _bare(get_args(annotation)[0])
    if get_origin(annotation) in (Union, types.UnionType):
        return Union[tuple(_bare(arg) for arg in get_args(annotation))]  # noqa: UP007 - built from a tuple
    return annotation
