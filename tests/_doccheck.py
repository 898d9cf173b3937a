"""Docs that cannot rot: the checks tests/test_docs.py runs on README.md and docs/*.md, and on
every text file of the repository for the last one.

- every `ftc-*` command line (in a fenced block, or an inline code span with arguments) parses
  with that tool's own argument parser (its entry point's `main`, stopped once parsed);
- every repository path named in an inline code span exists;
- every relative Markdown link resolves;
- no file narrates the development history (its rounds, sessions, issue numbers) instead of
  describing the project.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import re
import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros_ws' / 'src'

HISTORY = re.compile(
    r'\bround \d|\bsessions? \d|\bissues? #?\d+|\bthis (session|round)\b|\bround-\d', re.I)
_FENCE = re.compile(r'^```[^\n]*\n(.*?)^```', re.S | re.M)
_INLINE = re.compile(r'`([^`\n]+(?:\n[^`\n]+)?)`')
_LINK = re.compile(r'\]\(([^)\s]+)\)')
_PLACEHOLDER = re.compile(r'^[A-Z][A-Z0-9_]*(\.[a-z]+)?$')


def documents(root: Path = ROOT) -> list[Path]:
    return [root / 'README.md', *sorted((root / 'docs').glob('*.md'))]


def entry_points(root: Path = ROOT) -> dict[str, tuple[str, str]]:
    """{'ftc-sim': ('ftc_analysis.cli', 'sim_main'), ...} from the packages' setup.py."""
    out = {}
    for setup in (root / 'ros_ws' / 'src').glob('*/setup.py'):
        for name, module, func in re.findall(r"'(ftc-[a-z-]+) = ([\w.]+):(\w+)'",
                                              setup.read_text()):
            out[name] = (module, func)
    return out


# -- command lines ------------------------------------------------------------------------

def command_lines(text: str) -> list[str]:
    """The `ftc-*` command lines of a Markdown text: every such line of a fenced block
    (backslash continuations joined, a trailing `# comment` dropped), and every inline code
    span that starts with one and has arguments (a bare `ftc-run` or `ftc-sim campaign` in
    prose is a name, not a command line)."""
    found = []
    for block in _FENCE.findall(text):
        for line in re.sub(r'\\\n\s*', ' ', block).splitlines():
            line = re.sub(r'\s+#\s.*$', '', line).strip()
            if line.startswith('ftc-'):
                found.append(line)
    for span in _INLINE.findall(text):
        span = ' '.join(span.split())
        if not span.startswith('ftc-'):
            continue
        words = span.split()
        if len(words) >= 3 or any(w.startswith('-') for w in words[1:]):
            found.append(span)
    return found


class _Parsed(Exception):
    pass


def _argv(line: str) -> tuple[str, list[str]]:
    """(tool, argv) of a command line: a synopsis's [optional] brackets opened, placeholders
    (SCENARIO.yaml, N, DIR) given a value any argument type takes."""
    words = []
    for w in shlex.split(line):
        opened = w.startswith('[')
        w = w.lstrip('[')
        if opened or '[' not in w:  # `4]` closes a synopsis bracket; `KP=[1,2]` is a value
            w = w.rstrip(']')
        if w and w != '|':
            words.append(w)
    return words[0], ['1' if _PLACEHOLDER.match(w) else w for w in words[1:]]


def parse_error(line: str, tools: dict[str, tuple[str, str]]) -> str | None:
    """Why `line` does not parse with its tool's parser, or None. The tool's `main` runs
    until its outermost parse_args (or parse_known_args) returns: nothing after parsing is
    executed."""
    tool, argv = _argv(line)
    if tool not in tools:
        return f'{tool}: no such command (entry points: {sorted(tools)})'
    module, func = tools[tool]
    main = getattr(importlib.import_module(module), func)
    originals = {name: getattr(argparse.ArgumentParser, name)
                 for name in ('parse_args', 'parse_known_args')}
    depth = [0]

    def stopping(name):
        def parse(self, args=None, namespace=None):
            depth[0] += 1
            try:
                result = originals[name](self, args, namespace)
            finally:
                depth[0] -= 1
            if depth[0] == 0:  # the outermost parse is done: stop before the tool acts
                raise _Parsed
            return result
        return parse

    err = io.StringIO()
    for name in originals:
        setattr(argparse.ArgumentParser, name, stopping(name))
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            main(argv)
    except _Parsed:
        return None
    except SystemExit as exc:
        if exc.code in (0, None):  # --help
            return None
        return f'{line}: ' + (err.getvalue().strip().splitlines() or ['exit ' + str(exc.code)])[-1]
    finally:
        for name, method in originals.items():
            setattr(argparse.ArgumentParser, name, method)
    return f'{line}: {tool} ran without parsing arguments'


# -- paths and links ----------------------------------------------------------------------

def _packages(root: Path) -> set[str]:
    return {p.name for p in (root / 'ros_ws' / 'src').iterdir() if p.is_dir()}


def path_candidates(span: str) -> list[str]:
    """Repository paths in an inline code span: one word with a '/', not a ROS name (leading
    '/'), a URL, a run's output or a pattern."""
    if ' ' in span or '/' not in span or span.startswith(('/', '~', '$', 'results/', '-')):
        return []
    if '://' in span or re.search(r'[<>*{}=:]|\.\.\.|[A-Z]{3,}', span):
        return []
    if not re.search(r'\.(py|yaml|yml|md|sh|json|xml|txt|png|cfg|toml)$', span) \
            and not span.startswith(('ros_ws/', 'docs/', 'bench/', 'scripts/', 'tests/',
                                     'docker/', '.ci/')):
        return []
    return [span.rstrip('/')]


def resolves(path: str, root: Path = ROOT) -> bool:
    """Whether a path as the docs write it names a file of the repository: from the root, a
    package (`ftc_common/qos.py`, `fault_observer/config/observer.yaml`), a package's share
    (`share/ftc_bringup/foxglove/ftc.json`) or the install space, which mirrors the sources."""
    parts = Path(path).parts
    pkgs = _packages(root)
    tries = [root / path]
    m = re.match(r'ros_ws/install/(\w+)/share/\1/(.*)', path) or \
        re.match(r'share/(\w+)/(.*)', path)
    if m:
        tries.append(root / 'ros_ws' / 'src' / m.group(1) / m.group(2))
    m = re.match(r'ros_ws/install/(\w+)/lib/\1/([\w-]+)$', path)
    if m:
        setup = root / 'ros_ws' / 'src' / m.group(1) / 'setup.py'
        return setup.exists() and f"'{m.group(2)} = " in setup.read_text()
    if parts and parts[0] in pkgs:
        tries += [root / 'ros_ws' / 'src' / parts[0] / Path(*parts),
                  root / 'ros_ws' / 'src' / Path(*parts)]
    return any(p.exists() for p in tries)


def missing_paths(text: str, root: Path = ROOT) -> list[str]:
    return [p for span in _INLINE.findall(text) for p in path_candidates(span.strip())
            if not resolves(p, root)]


def broken_links(text: str, doc: Path) -> list[str]:
    out = []
    for target in _LINK.findall(text):
        if re.match(r'[a-z]+://|mailto:|#', target):
            continue
        if not (doc.parent / target.split('#')[0]).exists():
            out.append(target)
    return out


# -- history ------------------------------------------------------------------------------

TEXT_SUFFIXES = {'.py', '.md', '.sh', '.yaml', '.yml', '.txt', '.xml', '.cfg', '.toml', '.ini',
                 '.json', ''}
SKIP_DIRS = {'.venv', 'build', 'install', 'log', '.git', '__pycache__', 'results',
             '.hypothesis', '.pytest_locks'}


def text_files(root: Path = ROOT) -> list[Path]:
    out = []
    for p in root.rglob('*'):
        if any(part in SKIP_DIRS for part in p.relative_to(root).parts) or not p.is_file():
            continue
        if p.suffix in TEXT_SUFFIXES and p.stat().st_size < 2_000_000:
            out.append(p)
    return out


def history_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if HISTORY.search(line)]
