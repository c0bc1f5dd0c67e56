"""The reproduce report's Markdown: tables keep their columns whatever the cells hold."""
import re

from casshell.app.report import Document


def columns(line: str) -> int:
    """Cells of a Markdown table row (unescaped pipes between cells)."""
    return len(re.findall(r"(?<!\\)\|", line)) - 1


def table_rows_consistent(md: str) -> bool:
    """Every row of every table has as many cells as its header."""
    lines, ok, i = md.split("\n"), True, 0
    while i < len(lines):
        if lines[i].startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            n = columns(lines[i])
            j = i + 2
            while j < len(lines) and lines[j].startswith("| "):
                ok &= columns(lines[j]) == n
                j += 1
            i = j
        else:
            i += 1
    return ok


def test_pipes_in_cells_are_escaped(tmp_path):
    doc = Document("t")
    doc.table(["statement", "numbers"], [["max |Ks| is in the fold", "|Kphi| = 3\nsecond line"]])
    md, _ = doc.write(tmp_path)
    text = md.read_text()
    assert table_rows_consistent(text)
    assert "max \\|Ks\\| is in the fold" in text and "second line" in text
