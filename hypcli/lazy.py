"""Package names imported on first use (PEP 562), so that importing a package's torch-free
config module (`hypcli.agent.config`, ...) does not import torch with the rest of the package."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_attributes(package: str, sources: dict[str, str]) -> Callable[[str], Any]:
    """A module `__getattr__` for `package`: name N is imported from its submodule `sources[N]`
    when first asked for (`from package import N`, `package.N`)."""

    def __getattr__(name: str) -> Any:
        if name not in sources:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{sources[name]}"), name)

    return __getattr__
