"""The participant pages' translation catalogues as the tests read them: each language's ``django.po``,
parsed here so that no gettext tool is needed, and the English strings a translated page must not show."""
from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

LOCALE = Path(__file__).resolve().parent.parent / "evaluation" / "locale"
PLACEHOLDER = re.compile(r"%\(\w+\)[sdr]|\{\w+\}")


@dataclass(frozen=True)
class Entry:
    context: str | None
    msgid: str
    plural: str | None
    msgstrs: tuple[str, ...]  # one per plural form, or the one translation
    fuzzy: bool


def po_path(language: str) -> Path:
    return LOCALE / language / "LC_MESSAGES" / "django.po"


def entries(language: str) -> list[Entry]:
    """The catalogue's entries, its header left out."""
    found = []
    for block in po_path(language).read_text(encoding="utf-8").strip().split("\n\n"):
        fields: dict[str, str] = {}
        flags, key = [], None
        for line in block.splitlines():
            if line.startswith("#,"):
                flags += [f.strip() for f in line[2:].split(",")]
            elif line.startswith("#"):
                continue
            elif line.startswith('"'):
                fields[key] += ast.literal_eval(line)
            else:
                key, _, value = line.partition(" ")
                fields[key] = ast.literal_eval(value)
        if fields.get("msgid", "") == "":
            continue
        strs = tuple(v for k, v in sorted(fields.items()) if k.startswith("msgstr"))
        found.append(Entry(fields.get("msgctxt"), fields["msgid"], fields.get("msgid_plural"), strs, "fuzzy" in flags))
    return found


def _pattern(text: str) -> re.Pattern:
    """``text`` as shown on a page: its tags gone, its placeholders any words of the same line, whole words only."""
    shown = re.sub(r"<[^>]+>", "", text)
    parts = [re.escape(p) for p in PLACEHOLDER.split(shown)]
    return re.compile(r"(?<!\w)" + r"[^\n]+?".join(parts).strip() + r"(?!\w)")


def english_patterns(language: str) -> dict[str, re.Pattern]:
    """The English msgids that ``language`` translates differently (msgid -> its pattern): none of them may
    appear on a page of a study in ``language``. Placeholders alone (``%(question)s``) have no words to find."""
    patterns = {}
    for e in entries(language):
        for english in filter(None, (e.msgid, e.plural)):
            if english not in e.msgstrs and re.search(r"[A-Za-z]{2}", PLACEHOLDER.sub("", english)):
                patterns[english] = _pattern(english)
    return patterns


def same_in(language: str) -> list[re.Pattern]:
    """Whole-string patterns of the English msgids ``language`` keeps as they are ("Real" in Spanish)."""
    return [re.compile(_pattern(e.msgid).pattern.removeprefix(r"(?<!\w)").removesuffix(r"(?!\w)") + r"\Z")
            for e in entries(language) if e.msgid in e.msgstrs]
