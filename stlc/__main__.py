"""`python -m stlc ...` is the `stlc` command (`stlc.cli`)."""

from stlc.cli import entry

if __name__ == "__main__":
    entry()
