"""Every public name (every ``__all__``) appears in the API reference sources (docs/api)."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import evrctl

DOCS_API = Path(__file__).resolve().parents[1] / "docs" / "api"


def _public_modules() -> list[str]:
    names = ["evrctl"]
    for info in pkgutil.iter_modules(evrctl.__path__, "evrctl."):
        if not info.name.rsplit(".", 1)[-1].startswith("_"):
            names.append(info.name)
    return names


def _documented() -> dict[str, set[str]]:
    """Names listed on each page: ``module -> {name}``."""
    pages: dict[str, set[str]] = {}
    for path in DOCS_API.glob("evrctl*.rst"):
        text = path.read_text()
        listed = set(re.findall(r"^   ([A-Za-z_][A-Za-z0-9_]*)\s*$", text, flags=re.M))
        listed |= set(re.findall(r"^   \* - ``([A-Za-z_][A-Za-z0-9_]*)``", text, flags=re.M))
        pages[path.stem] = listed
    return pages


def test_every_public_name_is_in_the_api_reference() -> None:
    pages = _documented()
    missing = []
    for modname in _public_modules():
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", []):
            if name.startswith("_"):
                continue
            if name not in pages.get(modname, set()):
                missing.append(f"{modname}.{name}")
    assert not missing, (
        "not in docs/api (run `python docs/gen_api.py` and commit docs/api): " + ", ".join(missing)
    )


def test_api_index_links_every_page() -> None:
    index = (DOCS_API / "index.rst").read_text()
    for path in DOCS_API.glob("evrctl*.rst"):
        assert f"   {path.stem}\n" in index
