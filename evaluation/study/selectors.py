"""Reads of the perceptual study: the participant's current trial, responses for analysis, live counts."""
from __future__ import annotations

from dataclasses import dataclass

from django.db.models import Count, Q

from . import stats
from .models import Clip, Participant, Study, Trial


def participant_current_trial(participant: Participant) -> Trial | None:
    """The first unanswered trial (a reload resumes here); None when every trial is answered."""
    return (participant.trials.filter(response="").select_related("clip").order_by("index").first())


def participant_progress(participant: Participant) -> tuple[int, int]:
    """(answered, total) trials."""
    counts = participant.trials.aggregate(total=Count("id"), answered=Count("id", filter=~Q(response="")))
    return counts["answered"], counts["total"]


@dataclass(frozen=True)
class ResponseRow:
    """One answered trial, as exported to responses.csv."""

    participant: str
    trial_index: int  # 1-based, in the participant's order
    sentence: str
    condition: str
    response: str
    real: int  # 1 = judged real
    reaction_time_ms: int | None
    played_to_end: bool
    familiarisation: bool
    answered_at: str


def response_rows(study: Study) -> list[ResponseRow]:
    """Every answered trial of the study, familiarisation included (flagged)."""
    trials = (Trial.objects.filter(participant__study=study).exclude(response="")
              .order_by("participant__started_at", "participant_id", "index")
              .values_list("participant__public_id", "index", "clip__sentence__key", "clip__condition",
                           "response", "reaction_time_ms", "played_to_end", "familiarisation", "answered_at"))
    return [ResponseRow(p, i + 1, s, c, r, int(r == "real"), rt, played, fam, at.isoformat())
            for p, i, s, c, r, rt, played, fam, at in trials]


def responses_for_analysis(study: Study) -> list[stats.Response]:
    """The analysed responses: answered, and not familiarisation (those are stored but excluded)."""
    return [stats.Response(r.participant, r.sentence, r.condition, r.real)
            for r in response_rows(study) if not r.familiarisation]


def study_sentences(study: Study) -> list[str]:
    """Analysed sentence ids in the study's order (the figure's x axis)."""
    return list(study.sentences.filter(practice=False).values_list("key", flat=True))


@dataclass(frozen=True)
class ClipCount:
    sentence: str
    condition: str
    practice: bool
    analysed: int
    real: int


@dataclass(frozen=True)
class StudySummary:
    participants: int
    completed: int
    responses: int
    analysed: int
    clips: list[ClipCount]


def study_summary(study: Study) -> StudySummary:
    """Live counts for the dashboard: participants, responses, and analysed responses per clip."""
    people = study.participants.aggregate(n=Count("id"), done=Count("id", filter=Q(completed_at__isnull=False)))
    answered = Trial.objects.filter(participant__study=study).exclude(response="")
    analysed = Q(trials__familiarisation=False) & ~Q(trials__response="")
    clips = (Clip.objects.filter(sentence__study=study).order_by("sentence__position", "condition")
             .annotate(analysed=Count("trials", filter=analysed),
                       real=Count("trials", filter=analysed & Q(trials__response="real")))
             .values_list("sentence__key", "condition", "sentence__practice", "analysed", "real"))
    return StudySummary(people["n"], people["done"], answered.count(),
                        answered.filter(familiarisation=False).count(), [ClipCount(*c) for c in clips])
