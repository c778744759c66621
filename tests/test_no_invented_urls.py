"""No invented URL in the repository (issue 28): stlc has no public home yet, so README and
docs link with relative links, pyproject has no [project.urls], and every URL in a tracked
file points at a host (and, on GitHub, an owner) that exists and that this table names.

A new URL is a new row here, checked by whoever adds it; `stlc-dev` (the repository the old
links pointed at, which does not exist) is refused by name.
"""

from __future__ import annotations

import re
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# host -> why it is real; for github.com, the owners whose repositories we cite
KNOWN_HOSTS = {
    "download.pytorch.org": "torch's CPU wheels (make demo TORCH_INDEX=...)",
    "no-color.org": "the NO_COLOR convention",
    "force-color.org": "the FORCE_COLOR convention",
    "pre-commit.com": "pre-commit's documentation",
    "pygments.org": "Pygments' documentation",
    "docs.github.com": "GitHub Actions' workflow commands",
    "raw.githubusercontent.com": "the tmLanguage JSON schema (editors/vscode)",
    "github.com": "issues of the libraries we benchmark against",
    "127.0.0.1": "a test's own local server (tests/test_docs_site.py)",
}
KNOWN_GITHUB_OWNERS = {"mvcisback", "nickovic", "martinring"}
REFUSED = ("stlc-dev/",)
PENDING: set[str] = set()  # files whose invented URL is known and being removed (none now)
SELF = "tests/test_no_invented_urls.py"  # its examples of what the rule refuses
URL = re.compile(r"https?://([A-Za-z0-9.-]+)(/[^\s)\"'`>\]]*)?")


def tracked_text_files() -> dict[str, str]:
    try:
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                                check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    texts = {}
    for name in filter(None, listed):
        path = ROOT / name
        if not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" not in data[:8192]:  # binary files (figures) hold no links
            texts[name] = data.decode("utf-8", errors="replace")
    return texts


LOCK_FILES = ("package-lock.json",)
"""npm writes these: the registry's tarball URLs and each package's own funding links are the
packages' real addresses, so only `REFUSED` applies to them"""


def invented_urls(texts: dict[str, str]) -> list[str]:
    found = []
    for name, text in sorted(texts.items()):
        third_party = name.rsplit("/", 1)[-1] in LOCK_FILES
        for line_no, line in enumerate(text.splitlines(), 1):
            for match in URL.finditer(line):
                host, path = match.group(1), match.group(2) or ""
                owner = path.strip("/").split("/")[0]
                if any(r in path for r in REFUSED) or (not third_party and (
                        host not in KNOWN_HOSTS
                        or (host == "github.com" and owner not in KNOWN_GITHUB_OWNERS))):
                    found.append(f"{name}:{line_no}: {match.group(0)}")
    return found


def test_no_tracked_file_holds_an_invented_url() -> None:
    texts = {n: t for n, t in tracked_text_files().items() if n not in PENDING | {SELF}}
    assert invented_urls(texts) == []


def test_the_rule_sees_an_invented_url() -> None:
    texts = {"README.md": "see [docs](https://github.com/stlc-dev/stlc/blob/main/docs/x.md)\n",
             "a.py": 'url = "https://stlc.example.org/x"\n',
             "b.md": "[rtamt](https://github.com/nickovic/rtamt/issues/210)\n",
             "x/package-lock.json": '"funding": "https://github.com/chalk/chalk"\n'
                                    '"url": "https://github.com/stlc-dev/stlc"\n'}
    assert invented_urls(texts) == [
        "README.md:1: https://github.com/stlc-dev/stlc/blob/main/docs/x.md",
        "a.py:1: https://stlc.example.org/x",
        "x/package-lock.json:2: https://github.com/stlc-dev/stlc",
    ]


def test_pyproject_names_no_project_urls() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert "urls" not in project


def test_license_is_mit_and_declared_for_the_wheel_and_sdist() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license"] == "MIT"
    assert project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n\nCopyright (c) 2026 the stlc authors\n")
    assert "THE SOFTWARE IS PROVIDED \"AS IS\", WITHOUT WARRANTY OF ANY KIND" in text
