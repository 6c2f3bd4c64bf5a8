"""The study's paradigms (bundle format 3's ``"paradigm"``), their answers and their default texts.

Plain constants, no Django: the bundle reader, the models and the analysis share them. The default texts
are English, marked for the catalogues (``makemessages`` finds ``gettext_noop``) and translated where they
are shown (``Study.question`` and its siblings).
"""
from __future__ import annotations


def gettext_noop(text: str) -> str:
    """Marks ``text`` for the translation catalogues; it is translated when shown."""
    return text


REAL_OR_SYNTHESISED, AB, ACR, ACR_HR, MUSHRA = PARADIGMS = ("real-or-synthesised", "ab", "acr", "acr-hr", "mushra")
# 5 ... 1, ITU-T P.910's five-level scale; a bundle's catch answers name them in English, pages show them translated
ACR_LABELS = (gettext_noop("Excellent"), gettext_noop("Good"), gettext_noop("Fair"), gettext_noop("Poor"),
              gettext_noop("Bad"))
NO_PREFERENCE = "none"  # the stored A/B answer "No preference"
RATING_SCALE = {ACR: (1, 5), ACR_HR: (1, 5), MUSHRA: (0, 100)}  # the rating paradigms' scales
AGREEMENT_LEVEL = {ACR: "ordinal", ACR_HR: "ordinal", MUSHRA: "interval"}  # Krippendorff's alpha's level

_ACR_QUESTION = gettext_noop("How good was this video: how well did the lips match the speech?")
DEFAULT_QUESTION = {
    REAL_OR_SYNTHESISED: gettext_noop("Was this a real recording or synthesised?"),
    AB: gettext_noop("Which one's lips match the speech better?"),
    ACR: _ACR_QUESTION,
    ACR_HR: _ACR_QUESTION,
    MUSHRA: gettext_noop("How well do the lips of each video match the speech, compared with the reference?"),
}
_ACR_TASK = gettext_noop("rate each on a five-point scale from Excellent to Bad")
TASK = {
    REAL_OR_SYNTHESISED: gettext_noop(
        "decide for each whether it is a real recording or was synthesised by a computer"),
    AB: gettext_noop("compare them two at a time and say which one's lips match the speech better"),
    ACR: _ACR_TASK,
    ACR_HR: _ACR_TASK,
    MUSHRA: gettext_noop("rate several versions of each sentence against a reference on a scale from 0 to 100"),
}
DEFAULT_CONSENT = gettext_noop(
    "You will watch short videos of a talking face and {task}. It takes about 15 minutes. Taking part is "
    "voluntary; you may stop at any time, and you may ask for your responses to be deleted. "
    "We record your answers, your response times, your browser's name and, if a recruitment "
    "service sent you, the participant id it gave you; nothing else about you.")
_ACR_INSTRUCTIONS = gettext_noop(
    "Press Play to watch each video with the sound on. When it has finished, rate it: Excellent, Good, Fair, "
    "Poor or Bad. Each video plays once. The first few are for practice.")
DEFAULT_INSTRUCTIONS = {
    REAL_OR_SYNTHESISED: gettext_noop(
        "Press Play to watch each video with the sound on. When it has finished, choose Real if you think it is "
        "a recording of a real person, or Synthesised if you think a computer made it. Each video plays once. "
        "The first few are for practice."),
    AB: gettext_noop(
        "Each page shows two videos of the same sentence, A and B. Play both to the end with the sound on, then "
        "choose the one whose lips match the speech better. Each video plays once. The first few pages are for "
        "practice."),
    ACR: _ACR_INSTRUCTIONS,
    ACR_HR: _ACR_INSTRUCTIONS,
    MUSHRA: gettext_noop(
        "Each page shows one sentence in several versions, labelled by letters, and a reference. Play every "
        "version to the end with the sound on, then move its slider: 100 if it is as good as the reference, "
        "lower the further it falls short. One of the versions is the reference itself, hidden: give it 100 "
        "when you find it. You may replay the videos on a page. The first few pages are for practice."),
}
