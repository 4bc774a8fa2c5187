"""Parameter schemas of components, on pydantic.

A component declares its parameters as a nested ``Params`` class::

    class Params(ParamSchema):
        horizon: int = param(5, ge=1, doc="Prediction steps.")
        solver: Literal["osqp", "quadprog"] = param("osqp", doc="QP solver.")

Every parameter must have a default, a type, a one-line doc and, when numeric, bounds.
Unknown keys are errors. :func:`format_validation_error` turns pydantic's errors into
``path.to.key: must be >= 1, got 0`` lines.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from types import UnionType
from typing import Annotated, Any, ClassVar, Literal, Self, Union, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from pydantic_core import PydanticUndefined

__all__ = [
    "Artifact",
    "ArtifactFile",
    "NoParams",
    "ParamSchema",
    "ParameterError",
    "Parameterised",
    "format_validation_error",
    "param",
    "param_table",
]

_NUMERIC = (int, float)


class ArtifactFile:
    """Marks a string parameter as the path of an input file (a trained model, weights).

    The study layer resolves a relative path against the study file's folder, rejects a
    missing or unreadable file at that key, passes the component the absolute path and puts
    the file's SHA-256 into the session key and the manifest: changing one byte of the file
    re-runs exactly the sessions that use it under ``--resume``.
    """

    def __repr__(self) -> str:
        return "ArtifactFile()"


def _non_empty_path(value: str) -> str:
    if not value.strip():
        raise ValueError("an artifact path must not be empty (use None for no file)")
    return value


Artifact = Annotated[str, ArtifactFile(), AfterValidator(_non_empty_path)]
"""Type of an artifact parameter: ``model: Artifact | None = param(None, doc=...)``."""


def artifact_params(schema: type[BaseModel]) -> list[str]:
    """Names of the parameters of ``schema`` typed :data:`Artifact` (or ``Artifact | None``)."""
    # pydantic moves the metadata of a bare ``Artifact`` field into ``FieldInfo.metadata``
    return [
        name
        for name, info in schema.model_fields.items()
        if _has_marker(info.annotation) or any(isinstance(m, ArtifactFile) for m in info.metadata)
    ]


def _has_marker(annotation: Any) -> bool:
    if get_origin(annotation) is Annotated:
        return any(isinstance(m, ArtifactFile) for m in get_args(annotation)[1:])
    return any(_has_marker(a) for a in get_args(annotation))


class ParameterError(ValueError):
    """Invalid parameters; ``lines`` holds one ``path: problem`` line per error."""

    def __init__(self, lines: Sequence[str]):
        self.lines = list(lines)
        super().__init__("\n".join(self.lines))


def param(
    default: Any,
    *,
    doc: str,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
) -> Any:
    """Declare a component parameter.

    Parameters
    ----------
    default : Any
        Default value (required: every parameter has one).
    doc : str
        One-line description shown by ``hristudy plugins``.
    ge, gt, le, lt : float, optional
        Bounds (numeric parameters must have at least one).
    """
    if isinstance(default, list):
        if any(b is not None for b in (ge, gt, le, lt)):
            raise TypeError(
                "bounds apply to numbers; for a list parameter, annotate its items instead "
                "(e.g. list[Annotated[float, Field(ge=0)]])"
            )
        return Field(default_factory=lambda: list(default), description=doc)
    return Field(default, description=doc, ge=ge, gt=gt, le=le, lt=lt)


class ParamSchema(BaseModel):
    """Base class of component parameter schemas: frozen, unknown keys forbidden."""

    # strict: "0.5" is not a number and 1 is not a bool; a study file means what it says
    model_config: ClassVar[ConfigDict] = ConfigDict(
        extra="forbid", frozen=True, strict=True, validate_default=True
    )

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        problems = list(_schema_problems(cls))
        if problems:
            raise TypeError(f"{cls.__qualname__}: " + "; ".join(problems))


def _is_numeric(annotation: Any) -> bool:
    if annotation in _NUMERIC:
        return True
    origin = get_origin(annotation)
    if origin is None:
        return False
    args = [a for a in get_args(annotation) if a is not type(None)]
    return bool(args) and all(a in _NUMERIC for a in args) and origin is not list


def bounds_of(info: Any) -> dict[str, float]:
    """Return the numeric bounds of a pydantic ``FieldInfo`` as ``{"ge": 0, ...}``."""
    out: dict[str, float] = {}
    for meta in info.metadata:
        for cls, key in ((Ge, "ge"), (Gt, "gt"), (Le, "le"), (Lt, "lt")):
            if isinstance(meta, cls):
                out[key] = getattr(meta, key)
    return out


def _schema_problems(cls: type[BaseModel]) -> Iterable[str]:
    for name, info in cls.model_fields.items():
        if info.default is PydanticUndefined and info.default_factory is None:
            yield f"parameter {name!r} has no default"
        if not info.description:
            yield f"parameter {name!r} has no doc"
        if info.annotation is bool:
            continue
        if _is_numeric(info.annotation) and not bounds_of(info):
            yield f"numeric parameter {name!r} has no bounds (give ge/gt/le/lt)"


def param_table(schema: type[BaseModel]) -> list[dict[str, Any]]:
    """Describe a schema's parameters: name, type, default, bounds and doc per row."""
    rows = []
    for name, info in schema.model_fields.items():
        default = info.default if info.default_factory is None else info.default_factory()
        rows.append(
            {
                "name": name,
                "type": _type_name(info.annotation),
                "default": default,
                "bounds": bounds_of(info),
                "doc": info.description or "",
            }
        )
    return rows


def _type_name(annotation: Any) -> str:
    """A readable name: ``list[list[float]]``, not pydantic's ``Annotated[...]`` wrappers."""
    if get_origin(annotation) is Annotated:
        return _type_name(get_args(annotation)[0])
    if isinstance(annotation, type) and not get_args(annotation):
        return annotation.__name__
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Literal:
        return " | ".join(repr(a) for a in args)
    if origin in (Union, UnionType):
        return " | ".join(_type_name(a) for a in args)
    if origin is not None and args:
        name = getattr(origin, "__name__", str(origin))
        return f"{name}[{', '.join(_type_name(a) for a in args)}]"
    return str(annotation).replace("typing.", "")


_MESSAGES = {
    "greater_than_equal": "must be >= {ge}",
    "greater_than": "must be > {gt}",
    "less_than_equal": "must be <= {le}",
    "less_than": "must be < {lt}",
    "extra_forbidden": "unknown key",
    "missing": "is required",
}


def format_validation_error(
    error: ValidationError,
    prefix: str = "",
    known: Callable[[tuple[str | int, ...]], Iterable[str]] | None = None,
    tags: Iterable[str] = (),
) -> list[str]:
    """Turn a pydantic ``ValidationError`` into ``path: problem, got value`` lines.

    Parameters
    ----------
    error : ValidationError
        The error raised by pydantic.
    prefix : str
        Key path of the validated table in the study file (e.g. ``conditions.mpc.planner``).
    known : callable, optional
        For unknown-key errors: gives the allowed keys at a parent location.
    tags : iterable of str
        Discriminator values of tagged unions (e.g. analysis types): pydantic puts the chosen
        tag into the error location, where a user never wrote it.
    """
    from .suggest import did_you_mean

    lines = []
    tags = set(tags)
    errors = error.errors(include_url=False)

    def plain(loc: tuple) -> tuple:
        return tuple(p for p in loc if not _is_union_tag(p) and p not in tags)

    deeper = {plain(e["loc"])[:i] for e in errors for i in range(1, len(plain(e["loc"])))}
    for err in errors:
        if isinstance(err.get("input"), Mapping) and plain(err["loc"]) in deeper:
            continue  # a union's other members: the table's own errors say what is wrong
        tagged = tuple(p for p in err["loc"] if not _is_union_tag(p))
        loc = tuple(p for p in tagged if p not in tags)
        path = ".".join([prefix, *map(str, loc)] if prefix else map(str, loc)) or "(top)"
        kind = err["type"]
        template = _MESSAGES.get(kind)
        if template is not None:
            ctx = {
                k: f"{v:g}" if isinstance(v, float) else v for k, v in err.get("ctx", {}).items()
            }
            message = template.format(**ctx)
        else:
            message = err["msg"][0].lower() + err["msg"][1:]
        if kind == "extra_forbidden":
            allowed = list(known(tagged[:-1])) if known else []
            hint = did_you_mean(str(loc[-1]), allowed) if allowed else ""
            message += hint
        elif kind != "missing":
            message += f", got {err['input']!r}"
        lines.append(f"{path}: {message}")
    return lines


def _is_union_tag(part: str | int) -> bool:
    # pydantic inserts the chosen member of a union (e.g. 'str', 'function-after[...]')
    return isinstance(part, str) and ("[" in part or part in {"str", "int", "float", "dict"})


class NoParams(ParamSchema):
    """Schema of a class without parameters."""


class Parameterised:
    """A class configured by a validated ``Params`` schema (components and metrics).

    Parameters
    ----------
    **params
        Parameter values, validated against ``Params``.
    """

    name: ClassVar[str]
    kind: ClassVar[str]
    Params: ClassVar[type[ParamSchema]] = NoParams

    def __init__(self, **params: Any) -> None:
        self.params = self.validate_params(params)

    @classmethod
    def validate_params(cls, params: Mapping[str, Any], where: str = "") -> ParamSchema:
        """Validate ``params`` and return the schema instance.

        Raises
        ------
        ParameterError
            With one ``where.key: problem`` line per invalid value.
        """
        try:
            return cls.Params(**params)
        except ValidationError as exc:
            where = cls.parameter_place(where)
            fields = list(cls.Params.model_fields)
            raise ParameterError(format_validation_error(exc, where, lambda _: fields)) from None

    @classmethod
    def parameter_place(cls, where: str = "") -> str:
        """The place :class:`ParameterError` lines name: ``where``, or this component's kind
        and name when it is empty."""
        return where or f"{cls.kind} {cls.name!r}"

    @classmethod
    def from_params(cls, params: Mapping[str, Any], where: str = "") -> Self:
        """Construct from a mapping, raising :class:`ParameterError` naming ``where``."""
        cls.validate_params(params, where)
        return cls(**params)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"
