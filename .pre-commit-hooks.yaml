[
  {
    "id": "stlc-check",
    "name": "stlc check",
    "description": "Check .stl specs the way `stlc check` does: syntax, names, types and the schema each names; errors are located (file:line:col).",
    "entry": "stlc check",
    "language": "python",
    "files": "\\.stl$",
    "types": ["file"]
  },
  {
    "id": "stlc-fmt",
    "name": "stlc fmt",
    "description": "Rewrite .stl specs in canonical form (`stlc fmt --write`); with `args: [--check]` only report the files that are not.",
    "entry": "stlc fmt",
    "args": ["--write"],
    "language": "python",
    "files": "\\.stl$",
    "types": ["file"]
  }
]
