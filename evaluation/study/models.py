"""The perceptual study's data: studies, their sentence sets and clips, participants and their trials.

A *trial* is one clip shown to one participant (in A/B, a pair of clips); its answer lives on the trial
row, so a participant's responses are exactly their answered trials and a second answer has nowhere
to go. A MUSHRA page rates every condition of a sentence: one trial per clip, sharing the page. Business rules live in ``services.py`` (writes) and ``selectors.py`` (reads).
"""
from __future__ import annotations

import secrets
from pathlib import Path

from django.conf import settings
from django.core.validators import MaxValueValidator, MinValueValidator, RegexValidator
from django.db import models
from django.utils.translation import gettext

from .language import SOURCE_LANGUAGE, validate_language
from .paradigms import (DEFAULT_CONSENT, DEFAULT_INSTRUCTIONS, DEFAULT_QUESTION, PARADIGMS, REAL_OR_SYNTHESISED,
                        TASK)

RESPONSES = ("real", "synthesised")  # of the real-or-synthesised test; other paradigms: services.check_response

def opaque_token() -> str:
    return secrets.token_hex(16)


class Study(models.Model):
    class Design(models.TextChoices):
        ALL_CLIPS = "all", "Every clip, in a random order per participant"
        BALANCED = "balanced", "Each sentence once, conditions by Latin square"

    slug = models.SlugField(unique=True, validators=[RegexValidator(r"^[a-z0-9][a-z0-9-]*$")])
    title = models.CharField(max_length=200)
    is_open = models.BooleanField(default=False, help_text="Open studies take participants and responses.")
    design = models.CharField(max_length=16, choices=Design.choices, default=Design.ALL_CLIPS)
    familiarisation_trials = models.PositiveSmallIntegerField(
        default=5, validators=[MaxValueValidator(50)],
        help_text="The first responses of each participant, stored but excluded from the results.")
    paradigm = models.CharField(
        max_length=24, choices=[(p, p) for p in PARADIGMS], default=REAL_OR_SYNTHESISED, editable=False,
        help_text="The test the study runs, set by its first sentence set's bundle (format 3's \"paradigm\").")
    question_text = models.CharField("question", max_length=500, blank=True, help_text=(
        "The question each trial asks. Blank: the paradigm's default."))
    consent_text = models.TextField(blank=True, help_text="Blank: the paradigm's default.")
    instructions_text = models.TextField(blank=True, help_text="Blank: the paradigm's default.")
    language = models.CharField(
        max_length=16, default=SOURCE_LANGUAGE, validators=[validate_language], help_text=(
            "The language of the participant pages, whatever the browser asks (one study, one wording); "
            "the texts above are shown as written. Fixed once participants have answered."))
    allow_no_preference = models.BooleanField(
        "A/B: allow \"No preference\"", default=False,
        help_text="A/B studies only: offer a third answer, \"No preference\" (forced choice when off).")
    completion_redirect_url = models.URLField(blank=True, help_text=(
        "Optional. Where participants go when finished, e.g. a recruitment service's completion link; "
        "{code} is replaced by their completion code."))
    # ---- who is analysed: each exclusion rule a setting, each reason recorded (selectors.exclusions)
    catch_failures = models.PositiveSmallIntegerField(
        "catch failures tolerated", default=0, validators=[MaxValueValidator(50)],
        help_text="Catch trials a participant may get wrong and still be analysed; 0: any failure excludes.")
    exclude_straight_lining = models.BooleanField(
        "exclude straight-lining", default=True,
        help_text="Exclude a participant who gave the same answer on every analysed trial.")
    rushing_rt_ms = models.PositiveIntegerField(
        "rushing: minimum reaction time (ms)", default=150, validators=[MaxValueValidator(10_000)],
        help_text="Answers faster than this after the clip's end count as rushed; 0 turns the rule off.")
    rushing_share = models.FloatField(
        "rushing: tolerated share", default=0.25, validators=[MinValueValidator(0.0), MaxValueValidator(1.0)],
        help_text="A participant with more than this share of rushed answers is excluded.")
    # ---- the sound check before the first trial
    sound_check = models.BooleanField(
        default=True, help_text="Before the first trial, participants hear tones made by their browser and "
                                "type how many; two failures end the session.")
    screen_out_redirect_url = models.URLField(blank=True, help_text=(
        "Optional. Where participants who fail the sound check go, e.g. a recruitment service's screen-out "
        "link; {code} is replaced by the screen-out code."))
    screen_out_code = models.CharField(max_length=64, blank=True, help_text=(
        "Optional. The code shown to participants who fail the sound check (recruitment services ask for one)."))
    # ---- MUSHRA's post-screening (ITU-R BS.1534-3): raters who miss the hidden reference are excluded
    mushra_post_screening = models.BooleanField(
        "MUSHRA: post-screening", default=True,
        help_text="MUSHRA studies only: exclude a participant who rates the hidden reference below the "
                  "threshold on more than the tolerated share of pages.")
    mushra_reference_threshold = models.FloatField(
        "MUSHRA: hidden reference threshold", default=90.0, validators=[MinValueValidator(0.0), MaxValueValidator(100.0)])
    mushra_reference_share = models.FloatField(
        "MUSHRA: tolerated share of pages", default=0.15, validators=[MinValueValidator(0.0), MaxValueValidator(1.0)])
    latin_square_next = models.PositiveIntegerField(default=0, editable=False)
    created_at = models.DateTimeField(auto_now_add=True)

    class Meta:
        verbose_name_plural = "studies"
        ordering = ["-created_at"]

    def __str__(self) -> str:
        return self.slug

    # the experimenter's own texts as written; the paradigm's defaults in the language active (the study's,
    # on its pages)
    def question(self) -> str:
        return self.question_text or gettext(DEFAULT_QUESTION[self.paradigm])

    def consent(self) -> str:
        return self.consent_text or gettext(DEFAULT_CONSENT).format(task=gettext(TASK[self.paradigm]))

    def instructions(self) -> str:
        return self.instructions_text or gettext(DEFAULT_INSTRUCTIONS[self.paradigm])

    def conditions(self) -> list[str]:
        first = self.sentence_sets.order_by("id").first()
        return list(first.conditions) if first else []

    def real_condition(self) -> str | None:
        first = self.sentence_sets.order_by("id").first()
        return first.real_condition if first else None


class SentenceSet(models.Model):
    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="sentence_sets")
    name = models.CharField(max_length=200)
    conditions = models.JSONField()  # ["GT", "SW-DNN", "HMMI"], the manifest's order
    real_condition = models.CharField(max_length=64)
    source_filename = models.CharField(max_length=255, blank=True)
    imported_at = models.DateTimeField(auto_now_add=True)

    def __str__(self) -> str:
        return f"{self.study.slug}: {self.name}"


class Sentence(models.Model):
    sentence_set = models.ForeignKey(SentenceSet, on_delete=models.CASCADE, related_name="sentences")
    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="sentences")
    key = models.CharField(max_length=100)  # the manifest's id, e.g. "test-001"
    text = models.TextField(blank=True)
    practice = models.BooleanField(default=False)
    catch_answer = models.CharField(max_length=32, blank=True, help_text=(
        "Set on a catch trial: the right responses, '|'-separated ('synthesised'; '2|1' for an ACR rating of "
        "Poor or Bad; 'versus' in A/B: the other clip, condition 'catch-versus'). The catch clip's condition is 'catch'."))
    position = models.PositiveIntegerField()  # order in the study, for the figure

    class Meta:
        constraints = [models.UniqueConstraint(fields=["study", "key"], name="sentence_key_unique_in_study")]
        ordering = ["position"]

    def __str__(self) -> str:
        return self.key


class Clip(models.Model):
    """One sentence in one condition; stored and served under an opaque random token."""

    sentence = models.ForeignKey(Sentence, on_delete=models.CASCADE, related_name="clips")
    condition = models.CharField(max_length=64)
    token = models.CharField(max_length=32, unique=True, default=opaque_token, editable=False)
    size_bytes = models.PositiveBigIntegerField()
    duration_s = models.FloatField()

    class Meta:
        constraints = [models.UniqueConstraint(fields=["sentence", "condition"], name="one_clip_per_condition")]

    def __str__(self) -> str:
        return f"{self.sentence.key} [{self.condition}]"

    @property
    def path(self):
        return Path(settings.MEDIA_ROOT) / "clips" / f"{self.token}.mp4"


class Participant(models.Model):
    study = models.ForeignKey(Study, on_delete=models.CASCADE, related_name="participants")
    public_id = models.CharField(max_length=32, unique=True, default=opaque_token, editable=False)
    prolific_pid = models.CharField("PROLIFIC_PID", max_length=64, blank=True, db_index=True)
    recruitment_study_id = models.CharField("STUDY_ID", max_length=64, blank=True)
    recruitment_session_id = models.CharField("SESSION_ID", max_length=64, blank=True)
    seed = models.BigIntegerField()  # of this participant's trial order
    latin_square_row = models.PositiveIntegerField(null=True, blank=True)
    user_agent = models.CharField(max_length=300, blank=True)
    started_at = models.DateTimeField(auto_now_add=True)
    completed_at = models.DateTimeField(null=True, blank=True)
    completion_code = models.CharField(max_length=16, blank=True)
    sound_check_failures = models.PositiveSmallIntegerField(default=0)
    sound_check_passed_at = models.DateTimeField(null=True, blank=True)
    screened_out_at = models.DateTimeField(null=True, blank=True)  # failed the sound check twice: no trials

    class Meta:
        constraints = [models.UniqueConstraint(
            fields=["study", "prolific_pid"], condition=~models.Q(prolific_pid=""),
            name="one_participant_per_recruitment_id")]
        ordering = ["started_at"]

    def __str__(self) -> str:
        return self.prolific_pid or self.public_id[:8]


class Trial(models.Model):
    participant = models.ForeignKey(Participant, on_delete=models.CASCADE, related_name="trials")
    index = models.PositiveIntegerField()  # 0-based position in this participant's order
    # the page the trial is shown on, in order: its index, except in MUSHRA, where the trials (one per clip
    # rated) of one sentence share a page, in the order of their letters
    page = models.PositiveIntegerField()
    clip = models.ForeignKey(Clip, on_delete=models.PROTECT, related_name="trials")
    clip_b = models.ForeignKey(Clip, on_delete=models.PROTECT, related_name="trials_as_b", null=True, blank=True,
                               help_text="A/B only: the clip shown as B (``clip`` is A).")
    familiarisation = models.BooleanField(default=False)
    presented_at = models.DateTimeField(null=True, blank=True)
    # "real" / "synthesised"; ACR: "5" (Excellent) ... "1" (Bad); A/B: "A", "B" or "none"; MUSHRA: "0" ... "100"
    response = models.CharField(max_length=16, blank=True)
    answered_at = models.DateTimeField(null=True, blank=True)
    reaction_time_ms = models.PositiveIntegerField(null=True, blank=True)  # from the (last) clip's end to the click
    played_to_end = models.BooleanField(default=False)

    class Meta:
        constraints = [models.UniqueConstraint(fields=["participant", "index"], name="one_trial_per_index")]
        ordering = ["participant_id", "index"]

    def __str__(self) -> str:
        return f"{self.participant} #{self.index + 1}"


class AuditEntry(models.Model):
    """What experimenters did that removes data (a withdrawn consent), kept after the data is gone."""

    at = models.DateTimeField(auto_now_add=True)
    actor = models.CharField(max_length=150)
    action = models.CharField(max_length=64)
    study_slug = models.CharField(max_length=50)
    detail = models.TextField()

    class Meta:
        ordering = ["-at"]
        verbose_name_plural = "audit entries"

    def __str__(self) -> str:
        return f"{self.at:%Y-%m-%d %H:%M} {self.actor} {self.action} {self.study_slug}"
