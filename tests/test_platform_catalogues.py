"""The participant pages' catalogues (issue 36): every language a study may take has a complete catalogue,
with no empty or fuzzy entry, placeholders kept, and a committed ``.mo`` compiled from its ``.po`` as it is
now (so that a checkout needs no gettext tools); ITU-T P.800's ACR wording in German and Spanish."""
from __future__ import annotations

import gettext

import pytest

from catalogues import LOCALE, PLACEHOLDER, entries, po_path
from evaluation.study.language import study_languages

TRANSLATED = [code for code in study_languages() if code != "en"]


def test_german_and_spanish_are_shipped_beside_english():
    assert study_languages()[0] == "en" and {"de", "es"} <= set(TRANSLATED)


@pytest.mark.parametrize("language", TRANSLATED)
def test_no_entry_is_empty_or_fuzzy_and_every_placeholder_is_kept(language):
    found = entries(language)
    assert len(found) > 100
    for e in found:
        assert not e.fuzzy, f"{language}: fuzzy entry {e.msgid!r}"
        assert e.msgstrs and all(e.msgstrs), f"{language}: untranslated {e.msgid!r}"
        for text in e.msgstrs:
            assert sorted(PLACEHOLDER.findall(text)) == sorted(PLACEHOLDER.findall(e.msgid)), (language, e.msgid, text)


def test_the_catalogues_translate_the_same_strings():
    keys = {language: {(e.context, e.msgid) for e in entries(language)} for language in TRANSLATED}
    assert all(k == keys[TRANSLATED[0]] for k in keys.values())


@pytest.mark.parametrize("language", TRANSLATED)
def test_the_committed_mo_is_compiled_from_the_po_as_it_is(language):
    with open(LOCALE / language / "LC_MESSAGES" / "django.mo", "rb") as f:
        compiled = gettext.GNUTranslations(f)
    assert po_path(language).stat().st_size > 0
    for e in entries(language):
        if e.plural:
            got = tuple(compiled.npgettext(e.context, e.msgid, e.plural, n) if e.context else
                        compiled.ngettext(e.msgid, e.plural, n) for n in (1, 2))
            want = (e.msgstrs[0], e.msgstrs[-1])
        else:
            got = compiled.pgettext(e.context, e.msgid) if e.context else compiled.gettext(e.msgid)
            want = e.msgstrs[0]
        assert got == want, f"{language}: django.mo is older than django.po for {e.msgid!r} (make messages)"


@pytest.mark.parametrize("language, labels", [
    ("de", ["Ausgezeichnet", "Gut", "Ordentlich", "Dürftig", "Schlecht"]),
    ("es", ["Excelente", "Buena", "Aceptable", "Mediocre", "Mala"]),
])
def test_the_acr_labels_are_p800s_in_that_language(language, labels):
    table = {e.msgid: e.msgstrs[0] for e in entries(language) if e.context is None}
    assert [table[english] for english in ("Excellent", "Good", "Fair", "Poor", "Bad")] == labels
