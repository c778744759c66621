"""The argument parser both command lines (`stlc`, `mbrl`) build theirs from.

What goes in: what `argparse.ArgumentParser` takes; `HintingParser` is used as the plain one.
What comes out, beside argparse's own behaviour:

* a mistyped option or choice gets the closest real one (`difflib`, as our schema, config and
  registry errors do): `unrecognized arguments: --horizn 3; did you mean `--horizon`?`, or
  `invalid choice: 'evalute' (choose from ...); did you mean `evaluate`?`. An unknown option
  is matched against the options of the subcommand it was given to (and the top level's);
  Python 3.14's `suggest_on_error` does this, 3.11's argparse does not;
* `--help` shows each option's default after its help, `(default: X)`, where it has one worth
  showing (not None, False or an empty string) and its help does not already say it (help
  ending in `]`, as `[runs/TASK/model.pt]`, or naming a `default`) (`DefaultsFormatter`);
* an error prints the usage and `PROG: error: MESSAGE` on stderr and exits 2
  (`stlc.exitcodes.EXIT_USAGE`), as argparse does.

`mbrl` imports it as it imports `stlc.exitcodes`: what both command lines share, with
`doc_page` (`stlc.docs_links`), how a help line names a page of the documentation (a repository
path in a checkout, never in an installed wheel).
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from collections.abc import Iterable, Sequence
from typing import Any, NoReturn

from stlc.docs_links import doc_page
from stlc.exitcodes import EXIT_USAGE

__all__ = ["DefaultsFormatter", "HintingParser", "close_match", "doc_page"]

_UNRECOGNIZED = "unrecognized arguments: "
_INVALID_CHOICE = re.compile(
    r"invalid choice: (?P<value>'.*?'|\".*?\") \(choose from (?P<choices>.*)\)\Z")


def close_match(word: str, candidates: Iterable[str]) -> str | None:
    """The one candidate closest to `word` (difflib's ratio >= 0.6), or None."""
    found = difflib.get_close_matches(word, sorted(set(candidates)), n=1)
    return found[0] if found else None


class DefaultsFormatter(argparse.HelpFormatter):
    """argparse's formatter, with `(default: X)` after the help of an option that has one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help
        if not text or not action.option_strings or "default" in text \
                or text.rstrip().endswith("]"):
            return text
        default = action.default
        if default is None or default is False or default == "" \
                or default is argparse.SUPPRESS or isinstance(action, argparse._VersionAction):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list | tuple) else default
        return f"{text} (default: {str(shown).replace('%', '%%')})"


class HintingParser(argparse.ArgumentParser):
    """`argparse.ArgumentParser` with close-match hints in its errors and defaults in its
    help (see the module docstring); subparsers made by `add_subparsers` are of this class."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)
        self._parsed: argparse.Namespace | None = None

    def parse_known_args(  # type: ignore[override]
            self, args: Sequence[str] | None = None,
            namespace: argparse.Namespace | None = None) -> tuple[argparse.Namespace, list[str]]:
        parsed, extras = super().parse_known_args(args, namespace)
        self._parsed = parsed  # which subcommand ran: where an unknown option was meant
        return parsed, extras

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        sys.stderr.write(f"{self.prog}: error: {self.hinted(message)}\n")
        raise SystemExit(EXIT_USAGE)

    def hinted(self, message: str) -> str:
        """`message` with a `did you mean` for each unknown option or choice that has one."""
        if message.startswith(_UNRECOGNIZED):
            options = self._options_in_use()
            hints = []
            for token in message[len(_UNRECOGNIZED):].split(" "):
                if token.startswith("--"):
                    match = close_match(token.split("=", 1)[0], options)
                    if match is not None:
                        hints.append(match)
            if hints:
                return message + "; did you mean " + ", ".join(f"`{h}`" for h in hints) + "?"
            return message
        m = _INVALID_CHOICE.search(message)
        if m is not None:
            choices = re.findall(r"'([^']*)'|\"([^\"]*)\"", m["choices"])
            match = close_match(m["value"][1:-1], [a or b for a, b in choices])
            if match is not None:
                return f"{message}; did you mean `{match}`?"
        return message

    def _options_in_use(self) -> list[str]:
        """The long options of this parser and of the subcommand(s) the arguments chose."""
        options: list[str] = []
        parser: argparse.ArgumentParser | None = self
        while parser is not None:
            options += [s for a in parser._actions for s in a.option_strings
                        if s.startswith("--")]
            chosen = None
            for action in parser._actions:
                if isinstance(action, argparse._SubParsersAction) and self._parsed is not None:
                    name = getattr(self._parsed, action.dest, None)
                    chosen = action.choices.get(name) if isinstance(name, str) else None
            parser = chosen
        return options
