"""The documentation site's generated pages, as an mkdocs hook (mkdocs.yml `hooks:`).

What goes in: the code itself. What comes out, at every build, never committed:

- `index.md` from README.md (its `docs/X` links made site-relative);
- `reference/stlc.md` and `reference/mbrl.md`: one mkdocstrings entry (`::: name`) per public
  name of `API` below, read from the docstrings;
- `reference/cli.md`: every command and option of `stlc` and `mbrl`, read from their argparse
  parsers (`build_parser()`), so the reference cannot drift from `--help`;
- `gallery.md`: every figure under docs/figures, with the pages that show it;
- the error pages (docs/errors/) appended to the nav.

A relative link that leaves docs/ (`../benchmarks/README.md`) is kept as its text on the site
(there is no page to link to) and fails the build when the file it names does not exist.
tests/test_docs_site.py imports this file: every public name has an example that runs, every
option is in the CLI reference.
"""

from __future__ import annotations

import argparse
import ast
import functools
import importlib
import inspect
import logging
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
log = logging.getLogger("mkdocs.hooks.stlc")

# The public API, one row per module that exposes names: (module, names). `None` takes the
# module's own `__all__` (read from its source, so building imports neither torch nor
# gymnasium); a tuple lists the public names of a module that has no `__all__` of its own.
API: dict[str, tuple[tuple[str, tuple[str, ...] | None], ...]] = {
    "stlc": (("stlc", None),),
    "mbrl": (
        ("mbrl", None),
        ("mbrl.registration", ("ACC_ID", "PARKING_ID", "AUTOTRANS_ID", "register_envs")),
        ("mbrl.wrappers", None),
        ("mbrl.optim", None),
        ("mbrl.planner", ("MPCPlanner", "PlanInfo")),
        ("mbrl.config", ("PlanConfig",)),
    ),
}
API_TITLES = {
    "stlc": "The `stlc` API: parse, check, compile, monitor and mine specs",
    "mbrl": "The `mbrl` API: tasks, Gymnasium ids, the wrapper, optimisers and the planner",
}
# The command lines: (program, module with `build_parser()`)
CLIS = (("stlc", "stlc.cli"), ("mbrl", "mbrl.cli"))


def module_source(module: str) -> tuple[Path, ast.Module]:
    """The file of `module` (a package's `__init__.py`) under ROOT, parsed."""
    base = ROOT.joinpath(*module.split("."))
    path = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
    return path, ast.parse(path.read_text(encoding="utf-8"))


def declared_all(module: str) -> tuple[str, ...]:
    """`module.__all__`, read from its source."""
    _, tree = module_source(module)
    for node in tree.body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and node.targets[0].id == "__all__"):
            return tuple(ast.literal_eval(node.value))
    raise ValueError(f"{module} has no __all__")


def public_names(page: str) -> list[str]:
    """Every public name of an API page, dotted (`stlc.check`, `mbrl.optim.BoxOptimizer`)."""
    return [f"{module}.{name}" for module, names in API[page]
            for name in (names if names is not None else declared_all(module))]


def attribute_docstring(module: str, name: str) -> str | None:
    """The docstring under `name = ...` (or `name: T = ...`) in `module`'s source, following
    `from X import name` to where it is defined, as mkdocstrings reads it."""
    _, tree = module_source(module)
    body = tree.body
    for node, after in zip(body, [*body[1:], None], strict=True):
        target = (node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1
                  else node.target if isinstance(node, ast.AnnAssign) else None)
        if isinstance(target, ast.Name) and target.id == name:
            if (isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                return after.value.value
            return None
        if (isinstance(node, ast.ImportFrom) and node.module
                and any(alias.name == name and alias.asname is None for alias in node.names)):
            return attribute_docstring(node.module, name)
    return None


def docstring(dotted: str) -> str | None:
    """What the reference shows for a public name: a class's or function's own `__doc__`
    (not inherited, not a dataclass's generated signature), or a constant's or alias's
    attribute docstring."""
    module, _, name = dotted.rpartition(".")
    obj = getattr(importlib.import_module(module), name)
    if isinstance(obj, type):
        doc = obj.__dict__.get("__doc__")
        if doc and re.fullmatch(rf"{obj.__name__}\(.*\)", doc):
            return None  # the signature a dataclass without a docstring gets
        return doc if isinstance(doc, str) else None
    if inspect.isroutine(obj) or hasattr(obj, "__wrapped__"):  # functions, `@cache`d ones
        return obj.__doc__ if isinstance(obj.__doc__, str) else None
    return attribute_docstring(module, name)


def api_page(page: str) -> str:
    lines = [f"# {API_TITLES[page]}", "",
             "Generated from the docstrings at each build (docs/site_hooks.py); every entry's "
             "example runs as a doctest in the suite (tests/test_docs_site.py).", ""]
    current = None
    for dotted in public_names(page):
        module = dotted.rpartition(".")[0]
        if module != current and page != "stlc":
            lines += [f"## `{module}`", ""]
            current = module
        target = reference_target(dotted)
        lines += [f"::: {target}"]
        if target != dotted:  # shown under its public name
            lines += ["    options:", f'      heading: "{dotted}"',
                      f'      toc_label: "{dotted.rpartition(".")[2]}"']
        lines += [""]
    return "\n".join(lines)


def _bound_names(module: str) -> set[str]:
    _, tree = module_source(module)
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.ImportFrom | ast.Import):
            names.update(a.asname or a.name for a in node.names)
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(t.id for t in targets if isinstance(t, ast.Name))
    return names


def reference_target(dotted: str) -> str:
    """What mkdocstrings is asked for: the public path, or where the object is defined when
    the module only hands it out lazily (`mbrl.Task`, by the module's `__getattr__`) or when a
    submodule has the name too (`stlc.mine`, the function, not the module `stlc/mine.py`)."""
    module, _, name = dotted.rpartition(".")
    base = ROOT.joinpath(*module.split("."), name)
    if name in _bound_names(module) and not (base.is_dir() or base.with_suffix(".py").is_file()):
        return dotted
    obj = getattr(importlib.import_module(module), name)
    return f"{obj.__module__}.{obj.__qualname__}"


def _md(text: str) -> str:
    return " ".join(text.split()).replace("<", "&lt;")


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _option_line(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    """One argument as a list item: its flags and value, then its help as `--help` says it."""
    formatter = parser._get_formatter()
    shown = " / ".join(f"`{flag}`" for flag in action.option_strings) or \
        f"`{action.metavar or action.dest}`"
    if action.option_strings and action.nargs != 0:
        shown += f" `{formatter._format_args(action, action.dest.upper())}`"
    extra = []
    if action.choices is not None and action.metavar is not None:
        extra.append("one of " + ", ".join(f"`{c}`" for c in action.choices))
    if action.required and action.option_strings:
        extra.append("required")
    help_text = formatter._expand_help(action) if action.help else ""
    if (action.option_strings and action.nargs != 0
            and action.default not in (None, False, "", argparse.SUPPRESS)
            and "(default: " not in help_text):  # the parser's formatter may say it already
        extra.append(f"default `{action.default}`")
    return f"- {shown}: {_md(help_text)}" + (f" ({'; '.join(extra)})" if extra else "")


def command_reference(prog: str, parser: argparse.ArgumentParser, depth: int = 2) -> list[str]:
    """One section per command: its description, usage and every argument and option."""
    width = functools.partial(parser.formatter_class, width=88)
    parser.formatter_class = width  # type: ignore[assignment]
    lines = [f"{'#' * depth} `{prog}`", ""]
    if parser.description:
        lines += [_md(parser.description), ""]
    lines += ["```text", parser.format_usage().strip(), "```", ""]
    actions = [a for a in parser._actions
               if a.help is not argparse.SUPPRESS and not isinstance(a, argparse._SubParsersAction)]
    lines += [_option_line(parser, a) for a in actions] + [""]
    commands = list(_subparsers(parser))
    if commands:
        lines += ["Commands: " + ", ".join(f"`{name}`" for name, _ in commands) + ".", ""]
    for name, child in commands:
        lines += command_reference(f"{prog} {name}", child, depth + 1)
    return lines


def cli_page() -> str:
    lines = ["# Command-line reference", "",
             "Every command and option of `stlc` and `mbrl`, generated from their argument "
             "parsers at each build (docs/site_hooks.py), so it says what `--help` says. "
             "The conventions they share (exit codes, `-`, colour, output formats) are in "
             "[the CLI guide](../cli.md).", ""]
    for prog, module in CLIS:
        lines += command_reference(prog, importlib.import_module(module).build_parser())
    return "\n".join(lines)


def gallery_page() -> str:
    guides = {p.name: p.read_text(encoding="utf-8") for p in sorted(DOCS.glob("*.md"))}
    lines = ["# Gallery", "",
             "Every figure under docs/figures, with the guides that show it and explain how "
             "it was made.", ""]
    current = None
    for path in sorted(DOCS.glob("figures/**/*.png")):
        rel = path.relative_to(DOCS).as_posix()
        folder = path.parent.relative_to(DOCS / "figures").as_posix()
        if folder != current:
            lines += [f"## {folder if folder != '.' else 'other'}", ""]
            current = folder
        used = [f"[{name}]({name})" for name, text in guides.items() if rel in text]
        caption = f"`{rel}`" + (f", in {', '.join(used)}" if used else "")
        lines += [f"![{path.stem}]({rel}){{ loading=lazy width=640 }}", "", caption, ""]
    return "\n".join(lines)


def index_page() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.sub(r"\]\(docs/", "](", text)


GENERATED = {
    "index.md": index_page,
    "reference/stlc.md": lambda: api_page("stlc"),
    "reference/mbrl.md": lambda: api_page("mbrl"),
    "reference/cli.md": cli_page,
    "gallery.md": gallery_page,
}

# ---- the hook's events (mkdocs calls these by name) ---------------------------------------


def on_config(config: Any) -> Any:
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))  # the checkout's stlc and mbrl, not an installed copy
    errors = [{p.stem: f"errors/{p.name}"} for p in sorted(DOCS.glob("errors/E*.md"))]
    for entry in config.nav:
        if isinstance(entry, dict) and "Error index" in entry:
            entry["Error index"] = [{"All codes": "errors.md"}, *errors]
    return config


def on_files(files: Any, config: Any) -> Any:
    from mkdocs.structure.files import File

    for uri, make in GENERATED.items():
        if files.get_file_from_path(uri) is not None:
            files.remove(files.get_file_from_path(uri))
        files.append(File.generated(config, uri, content=make()))
    return files


_LINK = re.compile(r"(?<!!)\[([^\]]+)\]\(((?:\.\./)+[^)#\s]+)(#[^)\s]*)?\)")


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    # README.md (the index) links relative to the repository root, a guide to its folder
    base = ROOT if page.file.src_uri == "index.md" else (DOCS / page.file.src_uri).parent

    def outside(match: re.Match[str]) -> str:
        target = (base / match.group(2)).resolve()
        if not target.exists():
            log.warning("%s links to %s, which does not exist", page.file.src_uri, match.group(2))
        return match.group(1)

    markdown = _LINK.sub(outside, markdown)
    if base == ROOT:
        markdown = re.sub(r"(?<!!)\[([^\]]+)\]\((?!https?:|#)([^)#\s]+)(#[^)\s]*)?\)",
                          lambda m: _readme_link(m, page), markdown)
    return markdown


def _readme_link(match: re.Match[str], page: Any) -> str:
    target = match.group(2)
    if (DOCS / target).exists():
        return match.group(0)
    if not (ROOT / target).exists():
        log.warning("README.md links to %s, which does not exist", target)
    return match.group(1)
