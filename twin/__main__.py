"""`python -m twin` is the `twin` command."""

from __future__ import annotations

from .cli import console

console()
