"""The product's text speaks of the model and the thesis: no notes about how it was built.

README, docs, the package (code, comments, data files), the model files, the experiment
definitions, the skin data and the native plugins name no issue numbers and no roles of the
people who built them.
"""

from __future__ import annotations

import re

from pammorph_mj.core import resources

ROOT = resources.data_root("mjcf").parent
PROCESS_WORDS = re.compile(r"issue [0-9]+|issue #|the lead\b|the lead's|helper session", re.IGNORECASE)
PLACES = ("README.md", "docs", "pammorph_mj", "mjcf", "experiments", "skin", "native")
SUFFIXES = {".md", ".py", ".toml", ".xml", ".c", ".h", ".txt", ".csv"}


def _files():
    for place in PLACES:
        path = ROOT / place
        if path.is_file():
            yield path
        elif path.is_dir():
            yield from (p for p in sorted(path.rglob("*")) if p.is_file() and p.suffix in SUFFIXES
                        and "_native" not in p.parts and "__pycache__" not in p.parts)


def test_no_process_words_in_the_product():
    hits = [f"{p.relative_to(ROOT)}:{n}: {line.strip()[:100]}"
            for p in _files() for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
            if PROCESS_WORDS.search(line)]
    assert not hits, "process words in the product text:\n" + "\n".join(hits)


def test_the_check_catches_one():
    assert PROCESS_WORDS.search("the cell-design column said issue 14")
    assert PROCESS_WORDS.search("for the lead's plant")
    assert not PROCESS_WORDS.search("the leading edge; lead screws under lead shot")
