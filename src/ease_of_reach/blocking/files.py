"""The model files' validation: pydantic, like scenes, with the scene's one-line errors.

Both model formats (the paper's Eq. 4, :mod:`.model`; the per-direction model, :mod:`.directional`)
are a pydantic model per section built from the types below, and :func:`validate` turns the first
error into one line, ``{file}: {field}: {message}``, with the scene's formatter. Arrays are JSON lists
of numbers (no strings, booleans or nulls) read as float arrays of a given number of dimensions.
Lengths are metres.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PlainValidator, ValidationError, field_validator
from pydantic_core import PydanticCustomError

from ..errors import ErsError
from ..datafile import describe_errors

#: Every section: unknown fields are errors, values are not reassigned.
SECTION_CONFIG = ConfigDict(extra="forbid", frozen=True)

_M = TypeVar("_M", bound=BaseModel)


def invalid(message: str) -> PydanticCustomError:
    """The error a validator raises: ``message`` is the text after the field's name."""
    return PydanticCustomError("model_file", "{detail}", {"detail": message})


def validate(schema: type[_M], data: Any, source: str) -> _M:
    """``data`` validated as ``schema``; the first error is a one-line :class:`ErsError` naming
    ``source`` and the field."""
    try:
        return schema.model_validate(data)
    except ValidationError as e:
        errors = e.errors(include_url=False)
        field, message = describe_errors(errors, "invalid model file")
        raise ErsError(f"{source}: {field}: {' '.join(message.split())}") from None


def _finite(v: Any) -> float:
    """``v`` as a float if it is a JSON number (not a boolean) that is finite as a float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise invalid(f"must be a number, not {v!r}")
    try:
        f = float(v)
    except OverflowError:
        raise invalid("non-finite number") from None
    if not math.isfinite(f):
        raise invalid("non-finite number")
    return f


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise invalid(f"must be an integer, not {v!r}")
    return v


#: A finite JSON number, as a float.
Number = Annotated[float, PlainValidator(_finite)]
#: A JSON integer (not a boolean, not 1.0).
Integer = Annotated[int, PlainValidator(_integer)]


def _numbers_only(v: list) -> bool:
    """Whether nested lists hold only JSON numbers (no strings, booleans or nulls), at one depth."""
    kinds = set(map(type, v))
    if list in kinds:
        return kinds == {list} and all(_numbers_only(x) for x in v)
    return kinds <= {int, float}


def _array_of(ndim: int):
    def check(v: Any) -> np.ndarray:
        what = "a list of numbers" if ndim == 1 else "a rectangular list of lists of numbers"
        if not isinstance(v, list) or not _numbers_only(v):
            raise invalid(f"must be {what}")
        try:
            a = np.asarray(v, dtype=float)
        except ValueError:
            raise invalid(f"must be {what}") from None
        except OverflowError:
            raise invalid("non-finite number") from None
        if a.ndim != ndim:
            raise invalid(f"must be {ndim}-dimensional, not of shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise invalid("non-finite number")
        return a

    return check


#: Float arrays (``numpy.ndarray``) of 1 to 4 dimensions, from nested JSON lists of finite numbers.
Array1 = Annotated[Any, PlainValidator(_array_of(1))]
Array2 = Annotated[Any, PlainValidator(_array_of(2))]
Array3 = Annotated[Any, PlainValidator(_array_of(3))]
Array4 = Annotated[Any, PlainValidator(_array_of(4))]


def at_least(v: float, minimum: float, unit: str = "", strict: bool = False) -> float:
    """``v`` if it is ≥ ``minimum`` (> with ``strict``), else the error naming the bound."""
    if v < minimum or (strict and v == minimum):
        raise invalid(f"must be {'>' if strict else '≥'} {minimum:g}{unit}, not {v!r}")
    return v


def increasing(a: np.ndarray, uniform: bool = False) -> np.ndarray:
    """``a`` if it holds at least 2 strictly increasing values (evenly spaced with ``uniform``)."""
    if a.size < 2 or np.any(np.diff(a) <= 0):
        raise invalid("must hold at least 2 strictly increasing values")
    if uniform and not np.allclose(np.diff(a), a[1] - a[0], rtol=1e-6, atol=1e-9):
        raise invalid("must be evenly spaced")
    return a


def shaped(a: np.ndarray, shape: tuple, names: str) -> np.ndarray:
    """``a`` if its shape is ``shape`` (``names`` says what the sizes are)."""
    if a.shape != tuple(shape):
        raise invalid(f"shape {a.shape} is not {tuple(shape)} ({names})")
    return a


def fractions(a: np.ndarray) -> np.ndarray:
    """``a`` if it holds fractions in [0, 1]."""
    if np.any((a < 0) | (a > 1)):
        raise invalid("must hold fractions in [0, 1]")
    return a


def format_field(v: Any, expected: str, what: str) -> str:
    """A file's ``format`` (``None``: absent) if it is ``expected``; ``what`` names such a file."""
    if v is None:
        raise invalid(f"field required (not {what})")
    if v != expected:
        raise invalid(f"is {v!r}, not {expected!r} (not {what})")
    return v


def version_field(v: Any, supported: int | tuple[int, ...]) -> int:
    """A file's ``version`` (``None``: absent) if it is the integer ``supported`` or one of them (not 1.0,
    not True)."""
    if v is None:
        raise invalid("field required")
    ok = supported if isinstance(supported, tuple) else (supported,)
    if type(v) is not int or v not in ok:
        what = " or ".join(map(str, ok)) + (" (the versions this package reads)" if len(ok) > 1 else " (the version this package reads)")
        raise invalid(f"must be {what}, not {v!r}")
    return v


class ModelFile(BaseModel):
    """What every model file starts with: its ``format`` and ``version`` (the subclass's
    :attr:`FORMAT`, :attr:`VERSION`), its sample count and its free-form ``provenance``."""

    model_config = SECTION_CONFIG
    FORMAT: ClassVar[str]
    VERSION: ClassVar[int]
    WHAT: ClassVar[str]  # what such a file is, for "not a ..." errors

    format: Any = Field(default=None, validate_default=True)  # absent: an error naming what the file is not
    version: Any = Field(default=None, validate_default=True)
    n_samples: Integer
    provenance: dict[str, Any]

    @field_validator("format")
    @classmethod
    def _format(cls, v):
        return format_field(v, cls.FORMAT, cls.WHAT)

    @field_validator("version")
    @classmethod
    def _version(cls, v):
        return version_field(v, cls.VERSION)

    @field_validator("n_samples")
    @classmethod
    def _n_samples(cls, v):
        return at_least(v, 0)
