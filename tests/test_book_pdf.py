"""The pure helpers of ``make pdf``'s printer (tests/book_pdf.py, tests/pdf_pages.py).

Its printing is judged in test_browser.py.
"""

from __future__ import annotations

from book_pdf import section_pages
from pdf_pages import page_texts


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


def _pdf(pages: list[list[tuple[int, str]]]) -> bytes:
    """A PDF of A4 pages, each the lines ``(height in points from the foot, text)`` in Helvetica."""
    objects = ["<< /Type /Catalog /Pages 2 0 R >>", ""]
    kids = []
    for lines in pages:
        stream = " ".join(f"BT /F1 12 Tf 72 {y} Td ({text}) Tj ET" for y, text in lines)
        objects.append(f"<< /Length {len(stream)} >>\nstream\n{stream}\nendstream")
        objects.append(f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 595 842] /Contents {len(objects)} 0 R "
                       "/Resources << /Font << /F1 << /Type /Font /Subtype /Type1 /BaseFont /Helvetica >> >> >> >>")
        kids.append(f"{len(objects)} 0 R")
    objects[1] = f"<< /Type /Pages /Kids [{' '.join(kids)}] /Count {len(kids)} >>"
    out, offsets = b"%PDF-1.4\n", []
    for number, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{number} 0 obj\n{body}\nendobj\n".encode()
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    out += "".join(f"{o:010d} 00000 n \n" for o in offsets).encode()
    out += f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n".encode()
    return out


def test_page_texts_reads_each_page_in_order_top_to_bottom():
    # on each page the footer is written first but printed lowest: the text must end with it
    pdf = _pdf([[(40, "1"), (700, "Alpha heading"), (600, "alpha body")],
                [(40, "2"), (700, "Beta heading")]])
    texts = page_texts(pdf)
    assert len(texts) == 2
    assert texts[0].split() == ["Alpha", "heading", "alpha", "body", "1"]
    assert texts[1].split() == ["Beta", "heading", "2"]
