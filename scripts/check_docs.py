#!/usr/bin/env python3
"""Checks that the Markdown files' references exist: every relative link ``[text](path)`` and
image, resolved from the file's folder, and every source path cited in backticks (``a/b.rs``,
``scripts/setup.sh``: a path with a folder and a source file's extension), resolved from the
file's folder or the repository root. A link that leaves the repository is an error too.

    python3 scripts/check_docs.py [ROOT]

Prints one line per missing reference (file:line: what) and "N references checked, M missing";
exits 1 when any is missing. Run by the test command.
"""
import re
import subprocess
import sys
from pathlib import Path

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
CODE = re.compile(r"`([^`\s]+)`")
SOURCE = re.compile(r"^[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-*{}]+)+\.(rs|py|mjs|js|sh|toml|md|html|css)$")
# Paths a command writes (run outputs, caches), not files of the repository.
WRITTEN = ("runs/", "target/", "data/", "out/", "/tmp/", "www/dist/", "$", "~")


def tracked_markdown(root: Path) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "*.md"], cwd=root, capture_output=True, text=True, check=True)
    return [root / p for p in out.stdout.split()]


def link_target(md: Path, root: Path, target: str) -> tuple[Path, str] | None:
    """The file a relative link names (its anchor dropped), or None for external links."""
    if re.match(r"^[a-z]+:", target) or target.startswith("#"):
        return None
    path = target.split("#", 1)[0].split("?", 1)[0]
    if not path:
        return None
    return (md.parent / path).resolve(), path


def check_file(md: Path, root: Path) -> tuple[int, list[str]]:
    checked, missing = 0, []
    in_fence = False
    for n, line in enumerate(md.read_text(encoding="utf-8").splitlines(), 1):
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
            continue
        where = f"{md.relative_to(root)}:{n}"
        for target in LINK.findall(line):
            found = link_target(md, root, target)
            if found is None:
                continue
            checked += 1
            path, shown = found
            if not path.is_relative_to(root):
                missing.append(f"{where}: link `{shown}` points outside the repository")
            elif not path.exists():
                missing.append(f"{where}: link `{shown}` does not exist")
        if in_fence:
            continue
        for cited in CODE.findall(line):
            if not SOURCE.match(cited) or cited.startswith(WRITTEN) or any(c in cited for c in "*{}<>"):
                continue
            checked += 1
            candidates = [(md.parent / cited).resolve(), (root / cited).resolve()]
            inside = [c for c in candidates if c.is_relative_to(root)]
            if not inside:
                missing.append(f"{where}: cited path `{cited}` is outside the repository")
            elif not any(c.exists() for c in inside):
                missing.append(f"{where}: cited path `{cited}` does not exist")
    return checked, missing


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1]).resolve()
    checked, missing = 0, []
    for md in tracked_markdown(root):
        c, m = check_file(md, root)
        checked += c
        missing += m
    for line in missing:
        print(line)
    print(f"docs: {checked} references checked, {len(missing)} missing")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
