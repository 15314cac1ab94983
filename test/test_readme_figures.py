# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Every figure a README sentence quotes from a benchmark is in the results it names.

A sentence that names ``bench/results/NAME.md`` quotes those files: each number in it
(outside code spans) must appear among the numbers of the named files (tables and
notes), so that a re-run benchmark whose figures moved makes the README fail here until
it says what the files say.
"""

from pathlib import Path
import re

import pytest


ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r'(?<![\w.])-?\d+(?:[.,]\d+)*(?:\.\d+)?')
CITED = re.compile(r'bench/results/([\w-]+)\.md')


def sentences(text):
    """Return the README's sentences (list items and paragraphs split into sentences)."""
    out = []
    for block in re.split(r'\n\s*\n', text):
        for item in re.split(r'\n(?=- )', block):
            flat = ' '.join(item.split())
            out += [s for s in re.split(r'(?<=[.:;])\s+(?=[A-Z(`*])', flat) if s.strip()]
    return out


def numbers(text):
    """Return the numbers in ``text`` as floats (thousands separators dropped)."""
    found = set()
    for token in NUMBER.findall(text.replace('\u2212', '-')):
        token = token.replace(',', '')
        try:
            found.add(round(float(token), 6))
        except ValueError:
            pass
    return found


QUOTING = [(p, sorted(set(CITED.findall(p)))) for p in sentences(
    (ROOT / 'README.md').read_text()) if CITED.search(p)]


@pytest.mark.parametrize('paragraph, files', QUOTING,
                         ids=[f'{"+".join(f)}:{p.strip()[:30]}' for p, f in QUOTING])
def test_a_readme_sentence_quotes_only_figures_of_the_results_it_names(paragraph, files):
    held = set()
    for name in files:
        path = ROOT / 'bench/results' / f'{name}.md'
        assert path.is_file(), f'the README cites {path.name}, which is not in bench/results'
        held |= numbers(path.read_text())
    text = CITED.sub('', re.sub(r'`[^`]*`', lambda m: m.group(0) if 'results' in m.group(0)
                                else '', paragraph))
    missing = sorted(n for n in numbers(text) if n not in held)
    assert not missing, f'figures not in {files}: {missing}'
