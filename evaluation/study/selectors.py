"""Reads of the perceptual study: the participant's current trial, responses for analysis with the
exclusions the study's rules make, live counts."""
from __future__ import annotations

import functools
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


RESPONSE_COLUMNS = ["participant", "trial_index", "sentence", "condition", "response", "real",
                    "reaction_time_ms", "played_to_end", "familiarisation", "answered_at", "excluded",
                    "exclusion_reason"]


def exclusion_rules(study: Study) -> stats.ExclusionRules:
    return stats.ExclusionRules(catch_failures=study.catch_failures, straight_lining=study.exclude_straight_lining,
                                rushing_rt_ms=study.rushing_rt_ms, rushing_share=study.rushing_share)


def _answered_trials(study: Study):
    import pandas as pd

    fields = {"participant__public_id": "participant", "index": "trial_index", "clip__sentence__key": "sentence",
              "clip__condition": "condition", "response": "response", "reaction_time_ms": "reaction_time_ms",
              "played_to_end": "played_to_end", "familiarisation": "familiarisation", "answered_at": "answered_at",
              "clip__sentence__catch_answer": "catch_answer"}
    trials = (Trial.objects.filter(participant__study=study).exclude(response="")
              .order_by("participant__started_at", "participant_id", "index").values_list(*fields))
    table = pd.DataFrame(list(trials), columns=list(fields.values()))
    table["trial_index"] += 1  # 1-based, in the participant's order
    table["real"] = (table["response"] == "real").astype(int)
    table["reaction_time_ms"] = table["reaction_time_ms"].astype("Int64")
    table["familiarisation"] = table["familiarisation"].astype(bool)
    table["answered_at"] = [at.isoformat() for at in table["answered_at"]]
    return table


def response_table(study: Study):
    """Every answered trial of the study as a DataFrame of :data:`RESPONSE_COLUMNS` (+ ``catch_answer``).

    Familiarisation trials are included (flagged), catch trials too (condition ``catch``, their right
    response in ``catch_answer``), and so are excluded participants: ``excluded`` is True on every row of
    a participant the study's exclusion rules exclude, ``exclusion_reason`` says why.
    """
    table = _answered_trials(study)
    reasons = stats.exclusions(table, exclusion_rules(study))
    table = table.join(reasons[["excluded", "exclusion_reason"]], on="participant")
    table["excluded"] = table["excluded"].astype(bool)
    return table[RESPONSE_COLUMNS + ["catch_answer"]]


def analysed(table) -> list[stats.Response]:
    """The rows of :func:`response_table` that enter every aggregate, figure and test: not familiarisation,
    not a catch trial, not of an excluded participant."""
    keep = table[~table["familiarisation"] & (table["catch_answer"] == "") & ~table["excluded"]]
    return [stats.Response(*row) for row in keep[["participant", "sentence", "condition", "real"]]
            .itertuples(index=False)]


def responses_for_analysis(study: Study) -> list[stats.Response]:
    """The analysed responses of the study (see :func:`analysed`)."""
    return analysed(response_table(study))


def study_sentences(study: Study) -> list[str]:
    """Analysed sentence ids in the study's order (the figure's x axis)."""
    return list(study.sentences.filter(practice=False, catch_answer="").values_list("key", flat=True))


def participant_needs_sound_check(study: Study, participant: Participant) -> bool:
    """The study checks sound and this participant has neither passed nor started answering (a study whose
    sound check is turned on midway does not stop those already answering)."""
    return (study.sound_check and participant.sound_check_passed_at is None and participant.screened_out_at is None
            and not participant.trials.exclude(response="").exists())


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
    screened_out: int  # failed the sound check twice
    responses: int
    analysed: int  # responses in the results: not familiarisation, catch trials or excluded participants
    excluded: dict[str, int]  # participants excluded by each rule of stats.EXCLUSION_RULES, and "excluded" in all
    clips: list[ClipCount]


def study_summary(study: Study) -> StudySummary:
    """Live counts for the dashboard: participants, exclusions, and analysed responses per clip."""
    people = study.participants.aggregate(n=Count("id"), done=Count("id", filter=Q(completed_at__isnull=False)),
                                          out=Count("id", filter=Q(screened_out_at__isnull=False)))
    answered = _answered_trials(study)
    reasons = stats.exclusions(answered, exclusion_rules(study))
    kept = answered[~answered["familiarisation"] & (answered["catch_answer"] == "")
                    & ~answered["participant"].map(reasons["excluded"]).astype(bool)]
    counts = kept.groupby(["sentence", "condition"])["real"].agg(["size", "sum"])
    clips = []
    for key, condition, practice in (Clip.objects.filter(sentence__study=study, sentence__catch_answer="")
                                     .order_by("sentence__position", "condition")
                                     .values_list("sentence__key", "condition", "sentence__practice")):
        n, k = counts.loc[(key, condition)] if (key, condition) in counts.index else (0, 0)
        clips.append(ClipCount(key, condition, practice, int(n), int(k)))
    return StudySummary(people["n"], people["done"], people["out"], len(answered), len(kept),
                        {rule: int(reasons[rule].sum()) for rule in (*stats.EXCLUSION_RULES, "excluded")}, clips)


@dataclass(frozen=True)
class StudyAnalysis:
    mixed: stats.MixedFit | None  # None until there is enough to fit
    planning: list[stats.Plan]


def study_analysis(study: Study, *, half_width: float = 0.05) -> StudyAnalysis:
    """The dashboard's analysis of the analysed responses: the mixed-effects model and the planning line."""
    responses = responses_for_analysis(study)
    conditions = study.conditions()
    return StudyAnalysis(_mixed_effects(tuple(responses), tuple(conditions), study.real_condition()),
                         stats.planning(responses, conditions, target=half_width))


@functools.lru_cache(maxsize=16)
def _mixed_effects(responses: tuple, conditions: tuple, real_condition: str | None) -> stats.MixedFit | None:
    """The fit takes about a second for a few thousand responses: a page reload without new answers reuses it."""
    return stats.mixed_effects(list(responses), conditions=list(conditions), real_condition=real_condition)
