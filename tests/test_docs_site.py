"""The documentation site (mkdocs.yml, docs/site_hooks.py; `make docs`).

Fast: the generated CLI reference names every command, argument and option of `stlc` and
`mbrl` (read from the parsers themselves), and the gallery every figure.
Slow (tests/slow_tier.py): the site builds with `--strict` into a temporary folder, and a real
browser (headless Chromium, Debian's `/usr/bin/chromium`; skipped when absent), driven over
the DevTools protocol on a pipe, renders the index, an API page and a search: the search
index loads in the page's worker and answers with results.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import functools
import http.server
import importlib
import importlib.util
import json
import logging
import os
import select
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = Path("/usr/bin/chromium")


def site_hooks() -> ModuleType:
    spec = importlib.util.spec_from_file_location("site_hooks", ROOT / "docs" / "site_hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


HOOKS = site_hooks()


def every_command(prog: str, parser: argparse.ArgumentParser
                  ) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield prog, parser
    for name, child in HOOKS._subparsers(parser):
        yield from every_command(f"{prog} {name}", child)


def test_the_cli_reference_names_every_command_and_option() -> None:
    page = HOOKS.cli_page()
    seen = 0
    for prog, module in HOOKS.CLIS:
        for command, parser in every_command(prog, importlib.import_module(module).build_parser()):
            section = page.split(f"`{command}`\n", 1)[1]  # from its heading on
            section = section.split("\n#", 1)[0]
            assert f"usage: {command}" in section
            for action in parser._actions:
                if action.help is argparse.SUPPRESS or isinstance(
                        action, argparse._SubParsersAction):
                    continue
                names = action.option_strings or [action.metavar or action.dest]
                for name in names:
                    assert f"`{name}`" in section, f"{command}: {name} is not in the reference"
                    seen += 1
                if action.help:
                    assert " ".join(str(action.help).split())[:40] in section
    assert seen > 150  # stlc's and mbrl's commands hold well over that many


def test_the_cli_reference_sees_a_new_option() -> None:
    parser = argparse.ArgumentParser(prog="tool")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser("run", description="run it")
    run.add_argument("--budget-seconds", type=float, default=3.0, help="at most this long")
    text = "\n".join(HOOKS.command_reference("tool", parser))
    assert "### `tool run`" in text
    assert "- `--budget-seconds` `BUDGET_SECONDS`: at most this long (default `3.0`)" in text


def test_the_gallery_shows_every_figure() -> None:
    page = HOOKS.gallery_page()
    figures = sorted((ROOT / "docs" / "figures").rglob("*.png"))
    assert len(figures) > 40
    for figure in figures:
        assert f"]({figure.relative_to(ROOT / 'docs').as_posix()})" in page


def test_a_link_out_of_docs_is_kept_as_text_and_a_missing_one_is_a_warning(
        caplog: pytest.LogCaptureFixture) -> None:
    page = SimpleNamespace(file=SimpleNamespace(src_uri="traces.md"))
    text = ("see [the benchmarks](../benchmarks/README.md), [a lost file](../no/such.md) "
            "and [the CLI](cli.md#exit-codes)")
    with caplog.at_level(logging.WARNING):
        out = HOOKS.on_page_markdown(text, page, None, None)
    assert out == "see the benchmarks, a lost file and [the CLI](cli.md#exit-codes)"
    assert "traces.md links to ../no/such.md, which does not exist" in caplog.text
    assert "benchmarks" not in caplog.text  # strict mode fails on the warning, not on this


def test_the_index_is_the_readme_with_site_links() -> None:
    index = HOOKS.index_page()
    assert index.startswith("# stlc\n")
    assert "](results.md)" in index and "](docs/" not in index
    page = SimpleNamespace(file=SimpleNamespace(src_uri="index.md"))
    out = HOOKS.on_page_markdown(index, page, None, None)
    assert "[constraints.txt](constraints.txt)" not in out and "constraints.txt" in out


# ---- the built site, in a browser ---------------------------------------------------------


def _above_nine(fd: int) -> int:
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return moved


class DevTools:
    """Chromium's DevTools protocol over `--remote-debugging-pipe` (fd 3 in, fd 4 out):
    JSON messages, each ended by a NUL byte."""

    def __init__(self, profile: Path) -> None:
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # the child's ends above 9, so that moving them to 3 and 4 closes nothing needed
        to_browser_r, from_browser_w = (_above_nine(to_browser_r), _above_nine(from_browser_w))
        command = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
                   "--disable-dev-shm-usage", "--no-first-run", "--remote-debugging-pipe",
                   f"--user-data-dir={profile}", "about:blank"]
        # the browser reads fd 3 and writes fd 4; bash (dash takes one-digit fds only) puts
        # our pipe ends there
        shell = (f'exec "$@" 3<&{to_browser_r} 4>&{from_browser_w} '
                 f"{to_browser_r}<&- {from_browser_w}>&-")
        self.process = subprocess.Popen(["bash", "-c", shell, "bash", *command],
                                        pass_fds=(to_browser_r, from_browser_w),
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buffer = b""
        self._next_id = 0
        self.session = ""

    def call(self, method: str, params: dict[str, Any] | None = None, *,
             session: bool = True, timeout: float = 60.0) -> dict[str, Any]:
        self._next_id += 1
        message: dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if session and self.session:
            message["sessionId"] = self.session
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            while b"\0" not in self._buffer:
                ready, _, _ = select.select([self._from_browser], [], [],
                                            max(0.0, deadline - time.monotonic()))
                if not ready:
                    raise TimeoutError(f"no answer to {method} in {timeout} s")
                chunk = os.read(self._from_browser, 1 << 16)
                if not chunk:
                    raise ConnectionError("the browser closed the pipe")
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return dict(reply.get("result", {}))

    def open_page(self) -> None:
        target = self.call("Target.createTarget", {"url": "about:blank"}, session=False)
        attached = self.call("Target.attachToTarget",
                             {"targetId": target["targetId"], "flatten": True}, session=False)
        self.session = attached["sessionId"]

    def evaluate(self, expression: str) -> Any:
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True})
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 60.0) -> Any:
        """Evaluate `expression` until it is truthy; its last value."""
        deadline = time.monotonic() + timeout
        value = None
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.25)
        return value

    def goto(self, url: str) -> None:
        self.call("Page.navigate", {"url": url})
        self.wait_for("document.readyState === 'complete'")

    def close(self) -> None:
        with contextlib.suppress(OSError, ConnectionError, RuntimeError):  # already gone
            self.call("Browser.close", session=False, timeout=10)
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._to_browser)
        os.close(self._from_browser)


def build_site(out: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1",
           "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", *make_docs_flags(),
                           "--config-file", str(ROOT / "mkdocs.yml"), "--site-dir", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.fixture(scope="module")
def built_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings_handlers.python")
    site = tmp_path_factory.mktemp("docs") / "site"
    build_site(site)
    return site


def test_the_site_builds_strict_with_every_page(built_site: Path) -> None:
    for page in ("index.html", "reference/stlc.html", "reference/mbrl.html",
                 "reference/cli.html", "gallery.html", "errors.html", "errors/E0101.html",
                 "language.html", "search/search_index.json"):
        assert (built_site / page).is_file(), page
    index = json.loads((built_site / "search" / "search_index.json").read_text())
    locations = {doc["location"].split("#")[0] for doc in index["docs"]}
    assert {"reference/stlc.html", "reference/cli.html", "errors/E0606.html"} <= locations
    stlc_page = (built_site / "reference" / "stlc.html").read_text(encoding="utf-8")
    import stlc

    for name in stlc.__all__:
        assert f'id="stlc.{name}"' in stlc_page or f'id="stlc.{name}.{name}"' in stlc_page, name
    # `stlc.mine` and `stlc.monitor` are the functions, not the modules of the same name
    assert "doc-module-name" not in stlc_page
    assert "--n-traj" in (built_site / "reference" / "cli.html").read_text(encoding="utf-8")


def make_docs_flags() -> list[str]:
    """The flags `make docs` passes to mkdocs, read from the Makefile's recipe."""
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    recipe = makefile.split("\ndocs:", 1)[1].split("\n\n", 1)[0]
    line = next(line for line in recipe.splitlines() if "mkdocs build" in line)
    flags = line.split("mkdocs ", 1)[1].split()
    return [f for f in flags if f not in ("--site-dir", "site")]


@pytest.mark.parametrize("broken", ["[the guide](guide.md#no-such-part)",
                                    "[a page](missing.md)"])
def test_make_docs_flags_fail_on_a_broken_link(tmp_path: Path, broken: str) -> None:
    # mkdocs 1.6 with --quiet stops counting warnings and --strict passes anything
    pytest.importorskip("mkdocs")
    assert "--strict" in make_docs_flags() and "--quiet" not in make_docs_flags()
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text(f"# Home\n\nSee {broken}.\n")
    (docs / "guide.md").write_text("# Guide\n")
    (tmp_path / "mkdocs.yml").write_text(
        "site_name: t\nvalidation:\n  links:\n    anchors: warn\n")
    done = subprocess.run([sys.executable, "-m", "mkdocs", *make_docs_flags()],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode != 0 and "strict mode" in done.stdout + done.stderr


@pytest.fixture(scope="module")
def served(built_site: Path) -> Iterator[str]:
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:
            pass

    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(Quiet, directory=str(built_site)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DevTools]:
    if not (CHROMIUM.is_file() and shutil.which(str(CHROMIUM))):
        pytest.skip("no /usr/bin/chromium (Debian's chromium package)")
    if not shutil.which("bash"):
        pytest.skip("no bash to hand the DevTools pipe to the browser")
    tools = DevTools(tmp_path_factory.mktemp("chromium-profile"))
    try:
        tools.open_page()
        tools.call("Page.enable")
        tools.call("Runtime.enable")
        yield tools
    finally:
        tools.close()


def test_the_index_renders_in_a_browser(browser: DevTools, served: str) -> None:
    browser.goto(f"{served}/index.html")
    assert browser.evaluate("document.title").startswith("stlc")
    assert browser.evaluate("document.querySelector('article h1').textContent") \
        .startswith("stlc")
    assert "Write what a robot must do" in browser.evaluate(
        "document.querySelector('article').innerText")
    nav = browser.evaluate("[...document.querySelectorAll('.md-nav__link')]"
                           ".map(a => a.textContent.trim()).join('|')")
    for entry in ("stlc API", "Command line", "Error index", "Gallery"):
        assert entry in nav


def test_an_api_page_renders_in_a_browser(browser: DevTools, served: str) -> None:
    browser.goto(f"{served}/reference/stlc.html")
    headings = browser.evaluate("[...document.querySelectorAll('h2.doc-heading, "
                                "h3.doc-heading')].map(h => h.id)")
    assert "stlc.compile" in headings and "stlc.Kernel" in headings
    # the examples are rendered as highlighted code, prompts and all
    assert browser.evaluate("document.querySelectorAll('article .highlight .gp').length") > 50


def test_the_search_index_loads_and_answers_in_a_browser(browser: DevTools,
                                                        served: str) -> None:
    # Material opens its search with `?q=`; the worker fetches search/search_index.json
    browser.goto(f"{served}/index.html?q=publish_text")
    count = browser.wait_for(
        "document.querySelectorAll('.md-search-result__item').length", timeout=90)
    assert count, browser.evaluate("document.querySelector('.md-search-result__meta')"
                                   ".textContent.trim()")
    links = browser.evaluate("[...document.querySelectorAll('.md-search-result__item a')]"
                             ".map(a => a.getAttribute('href')).join(' ')")
    assert "reference/stlc.html#stlc.publish_text" in links
