"""What the formats share (``labels.formats.common``): the text of the bytes the tools
write (UTF-8, UTF-16 either order, with or without a mark), and the words people write
for a class."""

from __future__ import annotations

import pytest
from label_samples import PRAAT_SHORT_UNICODE

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.formats import decode_label_text, import_labels


def test_import_infers_contact_and_resolves_words() -> None:
    text = "0\t1\t\n1\t2\tcontact\n2\t3\tnon-contact\n3\t4\tambient\n4\t5\ttwig\n"
    back = import_labels(text, "audacity", bag_label="trunk")
    assert [(s.label, s.contact) for s in back] == [
        ("trunk", True), ("trunk", True), ("ambient", False), ("ambient", False),
        ("twig", True)]


def test_utf16_little_endian_and_without_a_mark_are_read() -> None:
    text = PRAAT_SHORT_UNICODE
    for raw in (b"\xff\xfe" + text.encode("utf-16-le"), text.encode("utf-16-le"),
                text.encode("utf-16-be"), b"\xef\xbb\xbf" + text.encode("utf-8")):
        assert decode_label_text(raw) == text


def test_undecodable_bytes_name_the_file() -> None:
    with pytest.raises(LabelFileError, match=r"a\.txt: is not UTF-8 text \(byte 10\)"):
        decode_label_text("0\t1\tfeuill\u00e9".encode("latin-1"), "a.txt")
    with pytest.raises(LabelFileError, match=r"is not UTF-16-BE text \(byte 4\)"):
        decode_label_text(b"\xfe\xff\x00F\xdc\x00", "a.TextGrid")  # a lone low surrogate
    with pytest.raises(LabelFileError, match="binary Praat file"):
        import_labels(b"ooBinaryFile\x08TextGrid\x00\x00", "textgrid", bag_label="leaf")
