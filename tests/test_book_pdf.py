"""The pure helpers of ``make pdf``'s printer (tests/book_pdf.py); its printing is judged in test_browser.py."""

from __future__ import annotations

from book_pdf import section_pages


def test_section_pages_finds_each_title_at_or_after_the_one_before():
    texts = ["Chapter 1 Introduction", "The ﬁrst idea\n and more", "Second part", "the FIRST IDEA again"]
    assert section_pages(texts, ["Introduction", "The first idea", "Second part"]) == [0, 1, 2]
    # a title already passed is looked for after the section before it, not from the start
    assert section_pages(texts, ["Second part", "The first idea"]) == [2, 3]


def test_section_pages_gives_none_for_a_title_not_printed_and_goes_on():
    texts = ["Alpha", "Beta", "Gamma"]
    assert section_pages(texts, ["Alpha", "Omega", "Gamma"]) == [0, None, 2]
    assert section_pages(texts, []) == []
    assert section_pages([], ["Alpha"]) == [None]
