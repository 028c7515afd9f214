"""Named parts of the pipeline: each config group's choices, with their schema and builder.

A :class:`Registry` maps the ``name`` of a config section (``model.name=cvae``,
``policy.name=sac``, ``gate.name=macura``) to a :class:`Part`: the dataclass that types the
section, the function that builds the part from it, and the checks of its values. Validation and
the recipes look parts up here and nowhere else, so a name that is not registered is a config
error that lists the registered ones, and a new world model (or gate, or policy learner) is its
own files plus one :meth:`Registry.register` call (:mod:`torchrl_cvae.pipeline.recipes`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any


class ConfigError(ValueError):
    """A config value that cannot run; the message names the key and the allowed values."""


@dataclass(frozen=True)
class Part:
    """One registered choice of a config group.

    Attributes:
        name: the section's ``name`` value.
        schema: the dataclass that types the section (fields ``MISSING``; values live in YAML).
        build: builds the part; its arguments are the group's (see the registry's ``builds``).
        check: checks the values of the whole validated config, raising :class:`ConfigError`.
        info: what other groups need to know of this choice (a world model's signal names).
    """

    name: str
    schema: type
    build: Callable[..., Any]
    check: Callable[[Any], None] | None = None
    info: dict[str, Any] = field(default_factory=dict)


class Registry:
    """The choices of one config group, by name.

    Example:
        >>> from dataclasses import dataclass
        >>> @dataclass
        ... class Noop:
        ...     name: str = "noop"
        >>> gates = Registry("gate", builds="a rollout gate")
        >>> _ = gates.register("noop", schema=Noop, build=lambda cfg: None)
        >>> gates.names()
        ['noop']
        >>> gates["tetris"]
        Traceback (most recent call last):
        ...
        torchrl_cvae.pipeline.registry.ConfigError: gate.name='tetris' is not known; choose one of ['noop'].
    """

    def __init__(self, group: str, *, builds: str) -> None:
        self.group, self.builds = group, builds
        self._parts: dict[str, Part] = {}

    def register(
        self,
        name: str,
        *,
        schema: type,
        build: Callable[..., Any],
        check: Callable[[Any], None] | None = None,
        **info: Any,
    ) -> Part:
        """Add ``name``; registering a name twice is an error (two homes for one part)."""
        if name in self._parts:
            raise ValueError(f"{self.group} {name!r} is registered already.")
        part = Part(name, schema, build, check, info)
        self._parts[name] = part
        return part

    def __getitem__(self, name: str) -> Part:
        if name not in self._parts:
            raise ConfigError(
                f"{self.group}.name={name!r} is not known; choose one of {self.names()}."
            )
        return self._parts[name]

    def __contains__(self, name: object) -> bool:
        return name in self._parts

    def __iter__(self) -> Iterator[Part]:
        return iter(self._parts.values())

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._parts)
