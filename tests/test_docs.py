"""The README stays short and runs; nothing it ever held is lost from the docs site.

The README keeps a few ``<!-- section: NAME -->`` blocks, each included by one docs page (MyST ``{include}`` with
``:start-after:`` / ``:end-before:``). The rest of what it held (:data:`FORMER_SECTIONS`, the 18 sections of the
README of 145,000 characters before issue 20) now lives on the docs pages as marked blocks of the same names, each
on exactly one page. So a section dropped from both, a marker renamed on one side, a block left open, or a section
in both places fails here; the Sphinx build (warnings as errors, in CI) catches a broken link or include.
"""

import doctest
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
START = re.compile(r"^<!-- section: ([\w-]+) -->$", re.M)
END = re.compile(r"^<!-- /section: ([\w-]+) -->$", re.M)
INCLUDE = re.compile(r"```\{include\} \.\./README\.md\n:start-after: <!-- section: ([\w-]+) -->\n"
                     r":end-before: <!-- /section: ([\w-]+) -->\n(?::[\w-]+:.*\n)*```")
#: Every section of the README before it shrank to a front page; each must still be in the README or on a page.
FORMER_SECTIONS = ("intro", "docs", "numbers", "words", "layout", "toolheads", "inputs", "core", "planner", "slice",
                   "batch", "steep", "printers", "simulate", "tune", "envs", "runtime", "conventions")
MAX_README_CHARS = 15_000


def sections(text: str) -> list[str]:
    """Names of the marked sections of ``text`` in order; AssertionError on an unbalanced or nested marker."""
    events = sorted([(m.start(), "start", m.group(1)) for m in START.finditer(text)]
                    + [(m.start(), "end", m.group(1)) for m in END.finditer(text)])
    names, open_ = [], None
    for _, kind, name in events:
        if kind == "start":
            assert open_ is None, f"section {name!r} opens inside {open_!r}"
            open_ = name
            names.append(name)
        else:
            assert open_ == name, f"'/section: {name}' closes {open_!r}"
            open_ = None
    assert open_ is None, f"section {open_!r} is never closed"
    return names


def section_text(text: str, name: str) -> str:
    """The text between ``name``'s markers (stripped)."""
    return text.split(f"<!-- section: {name} -->\n", 1)[1].split(f"<!-- /section: {name} -->", 1)[0].strip()


def pages() -> dict[str, str]:
    return {page.name: page.read_text() for page in sorted((ROOT / "docs").glob("*.md"))}


def included() -> dict[str, list[str]]:
    """README section name -> the docs pages that include it."""
    out: dict[str, list[str]] = {}
    for name, text in pages().items():
        for start, end in INCLUDE.findall(text):
            assert start == end, f"{name} includes from section {start!r} to the end of {end!r}"
            out.setdefault(start, []).append(name)
    return out


def held() -> dict[str, list[str]]:
    """Section name -> the docs pages that hold it as a marked block of their own (the include blocks aside)."""
    out: dict[str, list[str]] = {}
    for name, text in pages().items():
        for section in sections(INCLUDE.sub("", text)):
            out.setdefault(section, []).append(name)
    return out


def test_every_readme_section_is_on_one_docs_page():
    names = sections(README.read_text())
    assert len(names) == len(set(names)), "a section name appears twice in the README"
    inc = included()
    assert {n: inc.get(n) for n in names if len(inc.get(n, [])) != 1} == {}
    assert set(inc) <= set(names), f"docs pages include sections the README lacks: {set(inc) - set(names)}"


def test_nothing_the_readme_held_is_lost():
    in_readme, on_pages = set(sections(README.read_text())), held()
    assert {n: p for n, p in on_pages.items() if len(p) != 1} == {}, "a section is held by two pages"
    assert in_readme.isdisjoint(on_pages), f"held twice, README and a page: {in_readme & set(on_pages)}"
    assert [n for n in FORMER_SECTIONS if n not in in_readme | set(on_pages)] == []
    for name, (page,) in on_pages.items():
        assert len(section_text(pages()[page], name)) > 200, f"section {name!r} on {page} is (nearly) empty"


def test_readme_is_a_front_page():
    assert len(README.read_text()) <= MAX_README_CHARS


def test_readme_commands_are_the_ones_ci_runs():
    """CI installs as the README says and runs its test command: the README's bash lines are .ci/run's."""
    commands = re.findall(r"```bash\n(.*?)\n```", section_text(README.read_text(), "intro"), re.S)
    assert len(commands) == 2 and commands[0].startswith("pip install . && nozzlepath slice examples/dome.stl")
    assert commands[1] in (ROOT / ".ci" / "run").read_text().splitlines()


def test_readme_example_runs(tmp_path, monkeypatch):
    """The README's library example, as a doctest, in a scratch folder that sees the shipped examples."""
    example = section_text(README.read_text(), "example")
    (block,) = re.findall(r"```python\n(.*?)\n```", example, re.S)
    assert len(block.splitlines()) <= 30, "the example is over 30 lines"
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    parser = doctest.DocTestParser()
    test = parser.get_doctest(block, {}, "README example", os.fspath(README), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    result = runner.run(test)
    assert result.attempted >= 10 and result.failed == 0
    assert (tmp_path / "top.gcode").exists()


def test_sections_reads_balanced_markers():
    ok = "<!-- section: a -->\ntext\n<!-- /section: a -->\n<!-- section: b -->\n<!-- /section: b -->\n"
    assert sections(ok) == ["a", "b"]


@pytest.mark.parametrize("bad", [
    "<!-- section: a -->\ntext\n",
    "<!-- section: a -->\n<!-- section: b -->\n<!-- /section: b -->\n<!-- /section: a -->\n",
    "<!-- section: a -->\n<!-- /section: b -->\n",
    "<!-- /section: a -->\n",
])
def test_sections_refuses_unbalanced_markers(bad):
    with pytest.raises(AssertionError):
        sections(bad)
