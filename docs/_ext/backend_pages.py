"""One reference page per registered backend, generated from the registry at build time.

Each page is written from what the code declares — the backend's ``summary``, its class
docstring, its :class:`~riimpii.Capabilities` and its typed options
(:func:`riimpii.options.option_docs`) — so the reference cannot drift from the code:
a backend registered by another module of ``riimpii.solvers`` appears on the next
build. Pages go to ``reference/backends/`` (generated, not committed); hand-written
pages in ``backends/`` (e.g. ``backends/metaheuristics.md``) join the same toctree
when they exist.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sphinx.application import Sphinx

GENERATED = Path("reference") / "backends"
HAND_WRITTEN = Path("backends")

_CAPABILITY_FLAGS = ("is_exact", "is_stochastic", "supports_time_limit", "supports_warm_start",
                     "can_prove_infeasible")


def _underlined(title: str, mark: str) -> list[str]:
    return [title, mark * len(title), ""]


def _cell(text: Any) -> str:
    """One list-table cell: never empty (an empty cell breaks the table)."""
    text = str(text).strip()
    return text if text else "—"


def _list_table(header: list[str], rows: list[list[Any]], widths: str) -> list[str]:
    lines = [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", ""]
    for row in [header, *rows]:
        lines.append(f"   * - {_cell(row[0])}")
        lines += [f"     - {_cell(value)}" for value in row[1:]]
    return [*lines, ""]


def _kinds(backend: Any) -> str:
    return ", ".join(sorted(backend.capabilities.problem_kinds))


def backend_page(backend: Any) -> str:
    """The reST page of one backend."""
    from riimpii.options import option_docs
    from riimpii.registry import is_installed

    cls = type(backend)
    capabilities = backend.capabilities
    lines = [f".. _backend-{backend.name}:", "", *_underlined(f"``{backend.name}``", "=")]
    lines += [f"*{backend.summary}*", "", f".. autoclass:: {cls.__module__}.{cls.__qualname__}",
              "   :no-index:", ""]
    lines += _underlined("Capabilities", "-")
    rows = [["problem kinds", _kinds(backend)]]
    rows += [[flag.replace("_", " "), "yes" if getattr(capabilities, flag) else "no"]
             for flag in _CAPABILITY_FLAGS]
    if capabilities.requires:
        needs = ", ".join(f"``{module}``" for module in capabilities.requires)
        if capabilities.extra:
            needs += f" (``pip install 'riimpii[{capabilities.extra}]'``)"
        rows.append(["needs", needs])
    rows.append(["installed when these docs were built",
                 "yes" if is_installed(backend) else "no"])
    lines += _list_table(["capability", "value"], rows, "40 60")
    lines += _underlined("Options", "-")
    options = option_docs(backend.Options)
    if options:
        lines += _list_table(["option", "type", "default", "meaning"],
                             [[f"``{name}``", f"``{kind}``", f"``{default!r}``", doc]
                              for name, kind, default, doc in options], "18 16 16 50")
    else:
        lines += ["This backend has no options.", ""]
    if backend.expected_failures:
        lines += _underlined("Known conformance failures", "-")
        lines += [f"- ``{check}``: {reason}" for check, reason in backend.expected_failures.items()]
        lines.append("")
    kind = sorted(capabilities.problem_kinds)[0]
    lines += _underlined("Use", "-")
    lines += [".. code-block:: python", "",
              f"   result = riimpii.solve(problem, backend={backend.name!r}, seed=1)",
              "   print(result.summary())", "",
              f"From the command line: ``riimpii solve {kind}.json --backend {backend.name}``; "
              f"``riimpii backends {backend.name}`` prints this page's tables.", ""]
    return "\n".join(lines)


def index_page(registry: dict[str, Any], hand_written: list[str]) -> str:
    """The reST index of every backend, with the toctree of their pages."""
    lines = [".. _backends:", "", *_underlined("Backends", "="),
             "Every backend registered when this site was built, generated from the registry "
             "(``riimpii.backends()``). Each solves problems through the same call, "
             "``riimpii.solve(problem, backend=NAME)``, and passes the conformance suite "
             "(:mod:`riimpii.testing`).", ""]
    rows = [[f":ref:`{name} <backend-{name}>`", _kinds(backend),
             "yes" if backend.capabilities.is_exact else "no",
             "yes" if backend.capabilities.is_stochastic else "no", backend.summary]
            for name, backend in registry.items()]
    lines += _list_table(["backend", "problems", "exact", "stochastic", "summary"], rows,
                         "14 14 8 10 54")
    lines += [".. toctree::", "   :maxdepth: 1", "   :hidden:", ""]
    lines += [f"   {name}" for name in registry]
    lines += [f"   /{page}" for page in hand_written]
    return "\n".join([*lines, ""])


def _write_if_changed(path: Path, text: str) -> None:
    """Rewrite only on change, so an unchanged page is not re-read on the next build."""
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def generate(app: Sphinx) -> None:
    import riimpii

    source = Path(app.srcdir)
    folder = source / GENERATED
    folder.mkdir(parents=True, exist_ok=True)
    registry = riimpii.backends()
    pages = {f"{name}.rst": backend_page(backend) for name, backend in registry.items()}
    hand_written = sorted(
        page.relative_to(source).with_suffix("").as_posix()
        for pattern in ("*.md", "*.rst") for page in (source / HAND_WRITTEN).glob(pattern)
    )
    pages["index.rst"] = index_page(registry, hand_written)
    for stale in folder.glob("*.rst"):
        if stale.name not in pages:
            stale.unlink()
    for name, text in pages.items():
        _write_if_changed(folder / name, text)


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
