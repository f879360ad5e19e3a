"""Registries of predictors and generators: name -> class, with what each one needs.

Built-in entries register themselves with a decorator in their own module; third-party
ones come in through Python entry points (groups ``mi_pipeline.predictors`` and
``mi_pipeline.generators``, each entry point naming a module that registers on import, or
a class carrying a ``registry_entry`` dict of :meth:`Registry.register`'s arguments).
Everything that offers a choice of predictor or generator (the CLI, ``benchmark``, the
bench scripts, the stages) reads these registries.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from typing import Any

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Entry:
    """One registered predictor or generator.

    Attributes:
        name: the name users type (``--predictor NAME``).
        cls: the class; predictors are built as ``cls(name=..., weights=..., device=...)``,
            generators with ``cls.from_config(config, scene)``.
        summary: one line for listings.
        inputs: what it reads of a view: any of "rgb", "depth", "normals", "gt", "hyperfeatures"
            (predictors); "images" (generators that take the user's images).
        weights: default weights file or folder name under ``svbrdf/weights/`` (None: none needed).
        extra: the pip extra its optional dependencies come from (None: core only).
        provides_gt: generators only: whether its views come with ground-truth materials.
    """

    name: str
    cls: Any
    summary: str
    inputs: tuple[str, ...] = ()
    weights: str | None = None
    extra: str | None = None
    provides_gt: bool = False


class Registry:
    """Name -> :class:`Entry` for one kind of plugin ("predictor" or "generator")."""

    def __init__(self, kind: str, group: str, builtin: tuple[str, ...]) -> None:
        self.kind, self.group, self._builtin = kind, group, builtin
        self._entries: dict[str, Entry] = {}
        self._loaded = False

    def register(self, name: str, *, inputs: tuple[str, ...] = (), weights: str | None = None,
                 extra: str | None = None, provides_gt: bool = False, summary: str | None = None) -> Callable[[Any], Any]:
        """Class decorator adding ``name`` (may be stacked to register one class under several names)."""
        def add(cls: Any) -> Any:
            doc = summary or (cls.__doc__ or name).strip().splitlines()[0]
            self._entries[name] = Entry(name, cls, doc, tuple(inputs), weights, extra, provides_gt)
            return cls

        return add

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for module in self._builtin:
            importlib.import_module(module)
        for ep in metadata.entry_points(group=self.group):
            try:
                obj = ep.load()
            except Exception as e:  # a broken plugin must not take the built-in entries down
                log.warning("%s plugin %r could not be loaded: %s", self.kind, ep.name, e)
                continue
            if isinstance(obj, type) and hasattr(obj, "registry_entry"):
                self.register(ep.name, **obj.registry_entry)(obj)

    def names(self) -> tuple[str, ...]:
        """Every registered name, built-in ones first."""
        self._load()
        return tuple(self._entries)

    def get(self, name: str) -> Entry:
        """The entry called ``name``; ValueError naming the choices when there is none."""
        self._load()
        if name not in self._entries:
            raise ValueError(f"unknown {self.kind} {name!r} (have: {', '.join(self._entries)})")
        return self._entries[name]


PREDICTORS = Registry("predictor", "mi_pipeline.predictors", ("mi_pipeline.svbrdf.predictors",))
GENERATORS = Registry("generator", "mi_pipeline.generators", (
    "mi_pipeline.generate.render_gen", "mi_pipeline.generate.images_gen", "mi_pipeline.generate.diffusers_gen"))
