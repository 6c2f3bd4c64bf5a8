"""The languages a study's participant pages can speak: English, in which the templates are written, and each
language with a compiled catalogue under ``evaluation/locale/<code>/LC_MESSAGES/django.mo``.

Adding a language is adding its catalogue (docs/study.md says how); nothing here names one.
"""
from __future__ import annotations

from pathlib import Path

from django.core.exceptions import ValidationError
from django.utils.translation import get_language_info

SOURCE_LANGUAGE = "en"  # the templates' and the code's own wording; a study without a language speaks it
LOCALE_DIR = Path(__file__).resolve().parent.parent / "locale"


def study_languages() -> list[str]:
    """The language codes a study may take: English first, then every compiled catalogue's, sorted."""
    found = sorted(p.parent.parent.name.replace("_", "-").lower()
                   for p in LOCALE_DIR.glob("*/LC_MESSAGES/django.mo"))
    return [SOURCE_LANGUAGE, *found]


def language_choices() -> list[tuple[str, str]]:
    """``[(code, "code: name in that language"), ...]`` for a form's select."""
    return [(code, f"{code}: {get_language_info(code)['name_local']}") for code in study_languages()]


def validate_language(code: str) -> None:
    """Refuse a language without a catalogue, naming those there are."""
    if code not in study_languages():
        raise ValidationError(f"no catalogue for language {code!r}; the languages there are: "
                              f"{', '.join(study_languages())} (docs/study.md: adding a language)")
