"""Writes of the perceptual study: importing sentence sets, starting participants, answering trials.

Every function here keeps the database consistent on its own (one transaction, or for an answer guarded
statements that need none) and checks its input; views and commands only call them. The rules of the
paper's test live here: each participant's own random order (seed stored), the optional Latin-square
design, familiarisation trials (flagged, never deleted), first answer wins; catch trials placed among
the analysed trials at positions drawn per participant; the sound check before the first trial, whose
second failure ends the session with no trials. The other paradigms of bundle format 3 plan their own
trials: A/B every pair of conditions of every sentence, sides counterbalanced (:func:`plan_pairs`); MUSHRA
one page per sentence rating all its conditions (:func:`plan_pages`); ACR as the paper's test.
"""
from __future__ import annotations

import contextlib
import logging
import random
import re
import secrets
import shutil
import tempfile
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

from django.conf import settings
from django.core.exceptions import ValidationError
from django.db import transaction
from django.db.models import Count, Exists, F
from django.utils import timezone
from django.utils.translation import gettext

from .bundles import CATCH_CONDITION, VERSUS_CONDITION, Bundle, BundleError, read_bundle
from .language import validate_language
from .models import RESPONSES, AuditEntry, Clip, Participant, Sentence, SentenceSet, Study, Trial
from .paradigms import AB, ACR, ACR_HR, MUSHRA, NO_PREFERENCE, REAL_OR_SYNTHESISED

REFERENCE_CONDITION = "reference"  # MUSHRA's open reference: a copy of the real condition's clip, its own token

log = logging.getLogger("evaluation.study")

RECRUITMENT_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
MAX_REACTION_TIME_MS = 60 * 60 * 1000
SOUND_CHECK_ATTEMPTS = 2  # the second failure screens the participant out
SOUND_CHECK_TONES = (3, 7)  # the fewest and most tones a sound check plays


class StudyClosed(Exception):
    """The study takes no participants or responses now."""


class InvalidInput(ValueError):
    """Input refused; the message says what was expected and what came."""


# ------------------------------------------------------------------------------------------- studies
def study_create(*, slug: str, title: str = "", is_open: bool = False) -> Study:
    study = Study(slug=slug, title=title or slug, is_open=is_open)
    try:
        study.full_clean()
    except Exception as exc:
        raise InvalidInput(f"study {slug!r}: {'; '.join(_messages(exc))}") from None
    study.save()
    return study


def study_check_language(study: Study | None, language: str) -> None:
    """Refuse a language without a catalogue, and a change of language once participants have answered (one
    study's answers come from one wording)."""
    try:
        validate_language(language)
    except ValidationError as exc:
        raise InvalidInput(f"language: {exc.messages[0]}") from None
    if study is None or not study.pk:
        return
    stored = Study.objects.filter(pk=study.pk).values_list("language", flat=True).first()
    if stored is not None and language != stored:
        answers = Trial.objects.filter(participant__study=study.pk).exclude(response="").count()
        if answers:
            raise InvalidInput(f"language: the study's language cannot change from {stored!r} to {language!r}: "
                               f"participants have given {answers} answers in it")


def study_update(study: Study, **fields) -> Study:
    """Change the study's settings, checked as the model's fields are (the language by
    :func:`study_check_language`)."""
    if "language" in fields:
        study_check_language(study, fields["language"])
    for name, value in fields.items():
        setattr(study, name, value)
    try:
        study.full_clean(validate_unique=False)
    except Exception as exc:
        raise InvalidInput("; ".join(_messages(exc))) from None
    if study.design == Study.Design.BALANCED and study.familiarisation_trials and study.pk and \
            not study.sentences.filter(practice=True).exists() and study.sentences.exists():
        log.warning("study %s: balanced design without practice sentences: its familiarisation trials "
                    "come from the analysed sentences, so counts per clip are not exactly even", study.slug)
    study.save()
    return study


def _messages(exc) -> list[str]:
    if hasattr(exc, "message_dict"):
        return [f"{k}: {' '.join(v)}" for k, v in exc.message_dict.items()]
    return [str(exc)]


def study_import_bundle(*, slug: str, zip_path: str | Path, open_study: bool = False,
                        source_filename: str = "", replace: bool = False) -> SentenceSet:
    """Add the sentence set in the bundle at ``zip_path`` to study ``slug``, creating the study if new.

    ``replace``: the bundle's set replaces the study's sentence sets instead, which is refused once
    the study has participants (their trials point at the old clips).

    All or nothing: a refused bundle (:class:`BundleError`) leaves the database and the media folder
    as they were. The clips are checked and cleaned before the transaction, which only moves them.
    """
    media = Path(settings.MEDIA_ROOT)
    media.mkdir(parents=True, exist_ok=True)
    workdir = Path(tempfile.mkdtemp(prefix=".incoming-", dir=media))
    moved: list[Path] = []
    try:
        bundle = read_bundle(zip_path, workdir=workdir, max_bytes=settings.MAX_BUNDLE_BYTES)
        with transaction.atomic():
            study = Study.objects.select_for_update().filter(slug=slug).first()
            if study is None:
                study = study_create(slug=slug, is_open=open_study)
            elif open_study and not study.is_open:
                study.is_open = True
                study.save(update_fields=["is_open"])
            if replace:
                _remove_sentence_sets(study)
            sentence_set = _add_sentence_set(study, bundle, source_filename, moved)
        log.info("study %s: imported %r, %d sentences", slug, bundle.name, len(bundle.sentences))
        return sentence_set
    except BaseException:
        for path in moved:
            path.unlink(missing_ok=True)
        raise
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def _remove_sentence_sets(study: Study) -> None:
    people = study.participants.count()
    if people:
        raise BundleError(f"study {study.slug!r} has {people} participants; its sentences cannot be replaced "
                          "(their responses point at them): import into a new study instead")
    old_files = [clip.path for clip in Clip.objects.filter(sentence__study=study)]
    study.sentence_sets.all().delete()
    # the old clips go only once the replacement is committed
    transaction.on_commit(lambda: [path.unlink(missing_ok=True) for path in old_files])


def _add_sentence_set(study: Study, bundle: Bundle, source_filename: str, moved: list[Path]) -> SentenceSet:
    earlier = study.sentence_sets.order_by("id").first()
    if earlier is not None and bundle.paradigm != study.paradigm:
        raise BundleError(f"study {study.slug!r} runs the {study.paradigm} test; this bundle's paradigm is "
                          f"{bundle.paradigm!r}: import it into a new study")
    if earlier is None:
        fields = {"paradigm": bundle.paradigm}
        if bundle.question and not study.question_text:
            fields["question_text"] = bundle.question
        Study.objects.filter(pk=study.pk).update(**fields)
        for name, value in fields.items():
            setattr(study, name, value)
    if earlier is not None:
        if list(earlier.conditions) != bundle.conditions or earlier.real_condition != bundle.real_condition:
            raise BundleError(
                f"study {study.slug!r} has conditions {earlier.conditions} with real condition "
                f"{earlier.real_condition!r}; this bundle has {bundle.conditions} with {bundle.real_condition!r}")
        keys = [s.key for s in bundle.sentences] + [c.key for c in bundle.catch_trials]
        clash = sorted(study.sentences.filter(key__in=keys).values_list("key", flat=True))
        if clash:
            raise BundleError(f"study {study.slug!r} already has sentences {clash[:5]}")
    sentence_set = SentenceSet.objects.create(
        study=study, name=bundle.name, conditions=bundle.conditions,
        real_condition=bundle.real_condition, source_filename=source_filename[:255])
    position = study.sentences.count()
    clips_dir = Path(settings.MEDIA_ROOT) / "clips"
    clips_dir.mkdir(parents=True, exist_ok=True)
    for s in bundle.sentences:
        sentence = Sentence.objects.create(sentence_set=sentence_set, study=study, key=s.key, text=s.text,
                                           practice=s.practice, position=position)
        position += 1
        if bundle.paradigm == MUSHRA:  # the open reference, under a token of its own
            _add_clip(sentence, REFERENCE_CONDITION, s.clips[bundle.real_condition], moved, copy=True)
        for condition, bc in s.clips.items():
            _add_clip(sentence, condition, bc, moved)
    for catch in bundle.catch_trials:
        sentence = Sentence.objects.create(sentence_set=sentence_set, study=study, key=catch.key,
                                           catch_answer=catch.answer, position=position)
        position += 1
        _add_clip(sentence, CATCH_CONDITION, catch.clip, moved)
        if catch.versus is not None:
            _add_clip(sentence, VERSUS_CONDITION, catch.versus, moved)
    return sentence_set


def _add_clip(sentence: Sentence, condition: str, bc, moved: list[Path], *, copy: bool = False) -> Clip:
    clip = Clip.objects.create(sentence=sentence, condition=condition, size_bytes=bc.size_bytes,
                               duration_s=bc.duration_s)
    if copy:
        shutil.copyfile(bc.file, clip.path)
    else:
        bc.file.replace(clip.path)
    moved.append(clip.path)
    return clip


def study_set_open(study: Study, is_open: bool) -> Study:
    if is_open and not study.sentences.filter(practice=False, catch_answer="").exists():
        raise InvalidInput(f"study {study.slug!r} has no sentences yet; import a sentence set first")
    study.is_open = is_open
    study.save(update_fields=["is_open"])
    return study


# --------------------------------------------------------------------------------------- trial plan
@dataclass(frozen=True)
class PlannedSentence:
    position: int  # fixed place in the study: the Latin square's column
    practice: bool
    clips: dict[str, int]  # condition -> clip id
    catch: bool = False  # a catch trial: its one clip is shown to everyone, among the analysed trials


def plan_trials(sentences: list[PlannedSentence], *, conditions: list[str], design: str,
                familiarisation: int, seed: int, latin_row: int | None) -> list[tuple[int, bool]]:
    """One participant's trials in order: ``[(clip_id, is_familiarisation), ...]``.

    ``design="all"``: every clip of every analysed sentence, shuffled. ``design="balanced"``: each
    analysed sentence once, in condition ``conditions[(position + latin_row) % C]``, so that the C rows
    of the Latin square together show every clip once. Familiarisation trials come first: drawn from
    the practice sentences when there are any (the analysed trials then stay balanced), otherwise they
    are the first ``familiarisation`` trials of the order, as in the paper. Catch trials go last into
    the analysed part, each at a position drawn from this participant's seed, never in familiarisation.
    """
    rng = random.Random(seed)
    main = [s for s in sentences if not s.practice and not s.catch]
    practice = [s for s in sentences if s.practice]
    catch = [clip for s in sentences if s.catch for clip in s.clips.values()]
    if design == Study.Design.BALANCED:
        if latin_row is None:
            raise InvalidInput("a balanced design needs the participant's Latin-square row")
        order = [s.clips[conditions[(s.position + latin_row) % len(conditions)]] for s in main]
    else:
        order = [clip for s in main for clip in s.clips.values()]
    rng.shuffle(order)
    if practice:
        pool = [clip for s in practice for clip in s.clips.values()]
        rng.shuffle(pool)
        warmup = [pool[i % len(pool)] for i in range(familiarisation)]
    else:
        warmup, order = order[:familiarisation], order[familiarisation:]
    for clip in catch:
        order.insert(rng.randint(0, len(order)), clip)
    return [(clip, True) for clip in warmup] + [(clip, False) for clip in order]


@dataclass(frozen=True)
class PlannedTrial:
    clip: int
    familiarisation: bool
    page: int  # trials of one MUSHRA page share it; otherwise each trial has its own
    clip_b: int | None = None  # A/B: the clip shown as B


def plan_pairs(sentences: list[PlannedSentence], *, conditions: list[str], familiarisation: int, seed: int,
               row: int) -> list[PlannedTrial]:
    """One participant's A/B trials: every pair of conditions for every analysed sentence, once, shuffled.

    Sides are counterbalanced: pair j of the sentence in position i shows its first condition as A when
    ``(i + j + row) % 2 == 0``, so within a participant each pair appears in both orders (over sentences),
    and participants of the two rows see each (sentence, pair) in opposite orders (ITU-T P.910 asks for
    both orders). Familiarisation trials are pairs of practice sentences when there are any, otherwise the
    first ``familiarisation`` trials. A catch trial pairs its clip with its versus clip, the side drawn
    from the seed, placed among the analysed trials.
    """
    rng = random.Random(seed)

    def pairs(group):
        out = []
        for i, s in enumerate(sorted(group, key=lambda s: s.position)):
            for j, (x, y) in enumerate(combinations(conditions, 2)):
                a, b = (x, y) if (i + j + row) % 2 == 0 else (y, x)
                out.append((s.clips[a], s.clips[b]))
        return out

    order = pairs([s for s in sentences if not s.practice and not s.catch])
    rng.shuffle(order)
    practice = pairs([s for s in sentences if s.practice])
    if practice:
        rng.shuffle(practice)
        warmup = [practice[i % len(practice)] for i in range(familiarisation)]
    else:
        warmup, order = order[:familiarisation], order[familiarisation:]
    for s in sentences:
        if s.catch:
            pair = (s.clips[CATCH_CONDITION], s.clips[VERSUS_CONDITION])
            order.insert(rng.randint(0, len(order)), pair if rng.random() < 0.5 else pair[::-1])
    trials = [(a, b, True) for a, b in warmup] + [(a, b, False) for a, b in order]
    return [PlannedTrial(a, fam, i, b) for i, (a, b, fam) in enumerate(trials)]


def plan_pages(sentences: list[PlannedSentence], *, conditions: list[str], familiarisation: int,
               seed: int) -> list[PlannedTrial]:
    """One participant's MUSHRA pages: one per analysed sentence, in a random order, each rating every
    condition (the hidden reference among them) in a random order of letters. Familiarisation pages come
    from the practice sentences when there are any, otherwise they are the first ``familiarisation`` pages."""
    rng = random.Random(seed)

    def page(s):
        clips = [s.clips[c] for c in conditions]
        rng.shuffle(clips)
        return clips

    pages = [page(s) for s in sentences if not s.practice and not s.catch]
    rng.shuffle(pages)
    practice = [page(s) for s in sentences if s.practice]
    if practice:
        rng.shuffle(practice)
        warmup = [practice[i % len(practice)] for i in range(familiarisation)]
    else:
        warmup, pages = pages[:familiarisation], pages[familiarisation:]
    return [PlannedTrial(clip, fam, n) for n, (clips, fam) in
            enumerate([(p, True) for p in warmup] + [(p, False) for p in pages]) for clip in clips]


def plan_for(study: Study, sentences: list[PlannedSentence], *, seed: int, row: int | None) -> list[PlannedTrial]:
    """The participant's trials in the study's paradigm."""
    conditions, familiarisation = study.conditions(), study.familiarisation_trials
    if study.paradigm == AB:
        return plan_pairs(sentences, conditions=conditions, familiarisation=familiarisation, seed=seed, row=row or 0)
    if study.paradigm == MUSHRA:
        return plan_pages(sentences, conditions=conditions, familiarisation=familiarisation, seed=seed)
    plan = plan_trials(sentences, conditions=conditions, design=study.design, familiarisation=familiarisation,
                       seed=seed, latin_row=row)
    return [PlannedTrial(clip, fam, i) for i, (clip, fam) in enumerate(plan)]


def latin_rows(study: Study) -> int | None:
    """How many rows participants are spread over: the Latin square's, A/B's two side orders, or none."""
    if study.paradigm == AB:
        return 2
    if study.paradigm in (REAL_OR_SYNTHESISED, ACR, ACR_HR) and study.design == Study.Design.BALANCED:
        return len(study.conditions())
    return None


# ---------------------------------------------------------------------------------------- participants
def participant_start(*, study: Study, prolific_pid: str = "", recruitment_study_id: str = "",
                      recruitment_session_id: str = "", user_agent: str = "") -> Participant:
    """A new participant with their own trial order; the existing one for a known PROLIFIC_PID."""
    for label, value in (("PROLIFIC_PID", prolific_pid), ("STUDY_ID", recruitment_study_id),
                         ("SESSION_ID", recruitment_session_id)):
        if value and not RECRUITMENT_ID.match(value):
            raise InvalidInput(gettext("%(label)s must be 1-64 letters, digits, '_' or '-', got %(value)r")
                               % {"label": label, "value": value[:80]})
    with transaction.atomic():
        # The lock orders concurrent starts, so Latin-square rows are handed out evenly.
        study = Study.objects.select_for_update().get(pk=study.pk)
        if not study.is_open:
            raise StudyClosed(f"study {study.slug!r} is closed")
        if prolific_pid:
            existing = study.participants.filter(prolific_pid=prolific_pid).first()
            if existing is not None:
                return existing
        sentences = [PlannedSentence(s.position, s.practice, {c.condition: c.id for c in s.clips.all()},
                                     catch=bool(s.catch_answer))
                     for s in study.sentences.prefetch_related("clips")]
        if not any(not s.practice and not s.catch for s in sentences):
            raise StudyClosed(f"study {study.slug!r} has no sentences")
        rows = latin_rows(study)
        row = _least_used_row(study, rows) if rows else None
        seed = secrets.randbits(62)
        participant = Participant.objects.create(
            study=study, prolific_pid=prolific_pid, recruitment_study_id=recruitment_study_id,
            recruitment_session_id=recruitment_session_id, user_agent=user_agent[:300], seed=seed,
            latin_square_row=row)
        plan = plan_for(study, sentences, seed=seed, row=row)
        Trial.objects.bulk_create([Trial(participant=participant, index=i, page=t.page, clip_id=t.clip,
                                         clip_b_id=t.clip_b, familiarisation=t.familiarisation)
                                   for i, t in enumerate(plan)])
    return participant


def _least_used_row(study: Study, n_rows: int) -> int:
    """The Latin-square row with fewest participants (withdrawn and screened-out ones no longer count)."""
    used = dict(study.participants.filter(screened_out_at__isnull=True).order_by()
                .values_list("latin_square_row").annotate(n=Count("id")))
    return min(range(n_rows), key=lambda r: (used.get(r, 0), r))


def sound_check_tones(participant: Participant) -> int:
    """How many tones the participant's current sound check plays, drawn from their seed and attempt."""
    return random.Random(participant.seed * 8 + participant.sound_check_failures).randint(*SOUND_CHECK_TONES)


@dataclass(frozen=True)
class SoundCheck:
    passed: bool
    screened_out: bool  # the last attempt failed: the session ends, with no trials


def participant_sound_check(*, participant: Participant, heard: str) -> SoundCheck:
    """Score the number of tones the participant says they heard; the second failure screens them out.

    A screened-out participant keeps their row (so the screen-out is stored and counted) and loses their
    unanswered trials: they see none.
    """
    heard = heard.strip()
    if not heard.isdigit() or len(heard) > 2:
        raise InvalidInput(gettext("type the number of tones as digits, got %(heard)r") % {"heard": heard[:20]})
    with transaction.atomic():
        p = Participant.objects.select_for_update().get(pk=participant.pk)
        if not Study.objects.only("is_open").get(pk=p.study_id).is_open:
            raise StudyClosed("this study is closed and takes no more responses")
        if p.sound_check_passed_at is None and p.screened_out_at is None:
            if int(heard) == sound_check_tones(p):
                p.sound_check_passed_at = timezone.now()
            else:
                p.sound_check_failures += 1
                if p.sound_check_failures >= SOUND_CHECK_ATTEMPTS:
                    p.screened_out_at = timezone.now()
                    p.trials.filter(response="").delete()
            p.save(update_fields=["sound_check_failures", "sound_check_passed_at", "screened_out_at"])
    participant.refresh_from_db()
    return SoundCheck(p.sound_check_passed_at is not None, p.screened_out_at is not None)


def trial_present(trial: Trial) -> None:
    """Note when a trial was first shown, with the others of its page (a MUSHRA page shows several; a reload
    keeps the first time)."""
    if trial.presented_at is None:
        Trial.objects.filter(participant=trial.participant_id, page=trial.page,
                             presented_at__isnull=True).update(presented_at=timezone.now())


@dataclass(frozen=True)
class Answer:
    trial: Trial
    recorded: bool  # False: the trial had an answer already, which stands
    completed: bool  # the participant has now answered every trial


def trial_answer(*, participant: Participant, index: int, response: str, reaction_time_ms: int | None,
                 played_to_end: bool) -> Answer:
    """Record ``response`` for the participant's trial ``index``; a trial answered twice keeps the first.

    Two statements on the way every answer takes (it is the request a participant waits on most often):
    one read of the trial with what decides the answer (the study open, an earlier trial unanswered, a
    later one waiting), and one guarded update (trial unanswered, study open), which only the first of
    racing answers gets to make and none once the study has closed. No transaction is needed: answers go
    in order and are never taken back, so an earlier trial the read saw answered stays answered. The last
    answer completes the participant in one more guarded update, in one transaction with it.
    """
    if reaction_time_ms is not None and not 0 <= reaction_time_ms <= MAX_REACTION_TIME_MS:
        raise InvalidInput(gettext("reaction time must be 0 to %(most)d ms, got %(rt)d")
                           % {"most": MAX_REACTION_TIME_MS, "rt": reaction_time_ms})
    waiting = Trial.objects.filter(participant=participant.pk, response="")
    trial = (participant.trials.filter(index=index)
             .annotate(study_open=F("participant__study__is_open"), paradigm=F("participant__study__paradigm"),
                       no_preference=F("participant__study__allow_no_preference"),
                       earlier_waiting=Exists(waiting.filter(index__lt=index)),
                       later_waiting=Exists(waiting.filter(index__gt=index)))
             .first())
    if trial is None:
        if not Study.objects.filter(pk=participant.study_id, is_open=True).exists():
            raise StudyClosed("this study is closed and takes no more responses")
        raise InvalidInput(gettext("trial %(number)d does not exist for this participant") % {"number": index + 1})
    if not trial.study_open:
        raise StudyClosed("this study is closed and takes no more responses")
    if trial.paradigm == MUSHRA:
        raise InvalidInput("a MUSHRA page is answered as a whole (page_answer), not one trial at a time")
    check_response(trial.paradigm, response, no_preference=trial.no_preference)
    if trial.earlier_waiting and not trial.response:
        raise InvalidInput(gettext("trial %(number)d is not the current trial") % {"number": index + 1})
    completed = not trial.later_waiting and not trial.earlier_waiting
    recorded = False
    # the last answer and the completion together or not at all
    with transaction.atomic() if completed and not trial.response else contextlib.nullcontext():
        if not trial.response:
            fields = {"response": response, "answered_at": timezone.now(), "reaction_time_ms": reaction_time_ms,
                      "played_to_end": played_to_end}
            # no join in the update (a join makes Django filter by a subquery, which a racing update's
            # commit does not re-check): the study's state is an EXISTS beside the row's own guard
            still_open = Exists(Study.objects.filter(pk=participant.study_id, is_open=True))
            recorded = Trial.objects.filter(still_open, pk=trial.pk, response="").update(**fields) == 1
            if recorded:
                for name, value in fields.items():
                    setattr(trial, name, value)
            else:  # a racing answer to this trial came first, and stands; or the study closed meanwhile
                trial.refresh_from_db(fields=list(fields))
                if not trial.response:
                    raise StudyClosed("this study is closed and takes no more responses")
        if completed and (recorded or participant.completed_at is None):
            Participant.objects.filter(pk=participant.pk, completed_at__isnull=True).exclude(Exists(waiting)).update(
                completed_at=timezone.now(), completion_code=secrets.token_hex(4).upper())
    return Answer(trial, recorded, completed)


def check_response(paradigm: str, response: str, *, no_preference: bool = False) -> None:
    """Refuse an answer the paradigm's page cannot give, saying what it takes."""
    if paradigm in (ACR, ACR_HR):
        allowed = ["5", "4", "3", "2", "1"]
    elif paradigm == AB:
        allowed = ["A", "B"] + ([NO_PREFERENCE] if no_preference else [])
    elif paradigm == MUSHRA:
        if not (response.isdigit() and len(response) <= 3 and 0 <= int(response) <= 100):
            raise InvalidInput(gettext("a MUSHRA rating must be a whole number from 0 to 100, got %(response)r")
                               % {"response": response[:40]})
        return
    else:
        allowed = list(RESPONSES)
    if response not in allowed:
        raise InvalidInput(gettext("response must be one of %(allowed)s, got %(response)r")
                           % {"allowed": allowed, "response": response[:40]})


def page_answer(*, participant: Participant, page: int, ratings: dict[int, str], reaction_time_ms: int | None,
                played_to_end: bool) -> Answer:
    """Record a MUSHRA page: ``ratings`` maps each trial index on the page to its rating, "0" to "100".

    All or nothing, in one transaction that locks the participant (a participant's racing pages wait for
    each other): every trial of the page must be rated, the page must be the current one; a page answered
    already keeps its first ratings. Returns the page's first trial.
    """
    if reaction_time_ms is not None and not 0 <= reaction_time_ms <= MAX_REACTION_TIME_MS:
        raise InvalidInput(gettext("reaction time must be 0 to %(most)d ms, got %(rt)d")
                           % {"most": MAX_REACTION_TIME_MS, "rt": reaction_time_ms})
    for rating in ratings.values():
        check_response(MUSHRA, rating)
    with transaction.atomic():
        p = Participant.objects.select_for_update().get(pk=participant.pk)
        if not Study.objects.filter(pk=p.study_id, is_open=True).exists():
            raise StudyClosed("this study is closed and takes no more responses")
        trials = list(p.trials.filter(page=page).order_by("index"))
        if not trials:
            raise InvalidInput(gettext("page %(number)d does not exist for this participant") % {"number": page + 1})
        if trials[0].response:
            return Answer(trials[0], False, p.completed_at is not None)
        if p.trials.filter(page__lt=page, response="").exists():
            raise InvalidInput(gettext("page %(number)d is not the current page") % {"number": page + 1})
        indices = {t.index for t in trials}
        if set(ratings) != indices:
            missing = sorted(i + 1 for i in indices - set(ratings))
            raise InvalidInput(
                gettext("every clip on the page needs a rating: missing for trials %(missing)s") % {"missing": missing}
                if missing else gettext("ratings for trials not on page %(number)d: %(extra)s")
                % {"number": page + 1, "extra": sorted(i + 1 for i in set(ratings) - indices)})
        now = timezone.now()
        for t in trials:
            t.response, t.answered_at, t.reaction_time_ms, t.played_to_end = (
                ratings[t.index], now, reaction_time_ms, played_to_end)
        Trial.objects.bulk_update(trials, ["response", "answered_at", "reaction_time_ms", "played_to_end"])
        completed = not p.trials.filter(response="").exists()
        if completed:
            Participant.objects.filter(pk=p.pk, completed_at__isnull=True).update(
                completed_at=now, completion_code=secrets.token_hex(4).upper())
    return Answer(trials[0], True, completed)


def participant_delete(*, participant: Participant, actor: str, reason: str = "consent withdrawn") -> int:
    """Delete a participant and all their responses (withdrawn consent), logging it; returns responses deleted."""
    with transaction.atomic():
        answered = participant.trials.exclude(response="").count()
        AuditEntry.objects.create(
            actor=actor[:150], action="delete participant", study_slug=participant.study.slug,
            detail=f"participant {participant.public_id} ({participant.prolific_pid or 'anonymous'}) "
                   f"deleted, {answered} responses, reason: {reason}")
        participant.delete()
    log.info("study %s: %s deleted participant %s (%s)", participant.study.slug, actor, participant.public_id, reason)
    return answered
