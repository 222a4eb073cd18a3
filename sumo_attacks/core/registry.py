"""A registry of named classes (attacks, detectors) that refuses a second class of the same name."""

from __future__ import annotations

from typing import Generic, TypeVar

T = TypeVar("T", bound=type)


class Registry(Generic[T]):
    def __init__(self, kind: str):
        self.kind = kind  # "an attack", "a detector": for messages
        self._classes: dict[str, T] = {}

    def register(self, cls: T) -> T:
        """Class decorator: add `cls` under `cls.name`; a duplicate name is refused."""
        name = getattr(cls, "name", "")
        if not name:
            raise TypeError(f"{cls.__name__} has no name")
        if name in self._classes:
            raise ValueError(f"{self.kind} named {name!r} is already registered ({self._classes[name].__name__})")
        self._classes[name] = cls
        return cls

    def registered(self) -> dict[str, T]:
        """Every registered class by name, sorted by name."""
        return dict(sorted(self._classes.items()))


def load_entry_points(group: str) -> list[str]:
    """Import every module an installed package names under the entry-point group `group`
    (registration happens at import, as for the bundled classes); the names loaded.

    A plug-in that fails to import is reported as a warning and skipped, so one broken package
    does not take the command down."""
    import warnings
    from importlib.metadata import entry_points

    loaded = []
    for ep in entry_points(group=group):
        try:
            ep.load()
        except Exception as exc:  # noqa: BLE001 - a third-party plug-in's own failure
            warnings.warn(f"plug-in {ep.name!r} ({ep.value}) of {group} failed to load: {type(exc).__name__}: {exc}", stacklevel=2)
            continue
        loaded.append(ep.name)
    return loaded
