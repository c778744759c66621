"""Worst-case parse (and check) times near the `.stl` size cap, the figures docs/language.md gives.

What goes in: nothing (each case is generated); `--size BYTES` to measure below or above the cap.
What comes out: one line per case on stdout: its name, bytes, tokens, the diagnostic code it
ends in (or `ok`), and the CPU time of `stlc.parser.parse` then `stlc.checker.check` (best of
`--repeat` runs, `time.process_time`, so other users of a shared machine do not inflate it).

    .venv/bin/python benchmarks/parse_worst_case.py               # at the cap (256 KiB)
    .venv/bin/python benchmarks/parse_worst_case.py --size 65536 --repeat 3

The cases are what a hostile or careless user could write: every token an operator the parser
must reject or keep (`&` alone, `x > 0 &` chains nested past the depth limit), declarations by
the thousand, long comments, deep parentheses, a 256 KiB name, numbers, and error-table paths
(the syntax-error explainer lexes the tokens around the failure).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from stlc.checker import check
from stlc.diagnostics import StlError
from stlc.parser import MAX_SOURCE_BYTES, parse, tokens


def _fill(unit: str, size: int, head: str = "", tail: str = "") -> str:
    n = max(0, (size - len(head) - len(tail)) // len(unit))
    return head + unit * n + tail


CASES: dict[str, Callable[[int], str]] = {
    "ampersands": lambda n: _fill("&", n, "spec s = "),
    "ampersands spaced": lambda n: _fill("& ", n, "spec s = "),
    "and chain (too deep)": lambda n: _fill(" & x > 0", n, "signal x: float\nspec s = x > 0"),
    "and chain 150 deep, many specs": lambda n: _fill(
        "spec s%d = " + " & ".join(["x > 0"] * 150) + "\n", n, "signal x: float\n"),
    "sums (too deep)": lambda n: _fill("+1", n, "signal x: float\nspec s = x > 0"),
    "open parens": lambda n: _fill("(", n, "spec s = "),
    "balanced parens": lambda n: "spec s = " + "(" * (n // 2 - 8) + "x" + ")" * (n // 2 - 8),
    "not not not": lambda n: _fill("! ", n, "signal x: float\nspec s = ", "x"),
    "many specs": lambda n: _fill("spec s = x > 0\n", n, "signal x: float\n"),
    "many signals": lambda n: _fill("signal x: float\n", n),
    "comments": lambda n: _fill("# " + "c" * 70 + "\n", n, "", "signal x: float\nspec s = x>0\n"),
    "one long name": lambda n: "spec " + "a" * (n - 20) + " = true",
    "numbers": lambda n: _fill("1 ", n, "spec s = "),
    "commas": lambda n: _fill(",", n, "spec s = min(1"),
    "brackets": lambda n: _fill("[", n, "spec s = always"),
    "unknown characters": lambda n: _fill("x ", n, "spec s = ", "$"),
}


def _tagged(case: str, text: str) -> str:
    # distinct spec names where a case wants them (`%d`)
    if "%d" not in text:
        return text
    parts = text.split("%d")
    return "".join(p + (str(i) if i < len(parts) - 1 else "") for i, p in enumerate(parts))


def measure(text: str, repeat: int) -> tuple[str, float]:
    best = float("inf")
    outcome = "ok"
    for _ in range(repeat):
        start = time.process_time()
        try:
            check(parse(text))
        except StlError as exc:
            outcome = exc.diagnostics[0].code
        best = min(best, time.process_time() - start)
    return outcome, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=MAX_SOURCE_BYTES, help="bytes per case")
    ap.add_argument("--repeat", type=int, default=1, help="runs per case (best is shown)")
    ap.add_argument("--only", help="run the cases whose name contains this")
    args = ap.parse_args()
    print(f"{'case':34} {'bytes':>8} {'tokens':>8} {'result':>7} {'seconds':>8}")
    for name, make in CASES.items():
        if args.only and args.only not in name:
            continue
        text = _tagged(name, make(args.size))[: args.size]
        n_tokens = sum(1 for _ in tokens(text))
        outcome, seconds = measure(text, args.repeat)
        print(f"{name:34} {len(text.encode()):8d} {n_tokens:8d} {outcome:>7} {seconds:8.2f}",
              flush=True)


if __name__ == "__main__":
    main()
