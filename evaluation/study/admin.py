"""The Django admin over every model of the study."""
from django.contrib import admin

from .models import AuditEntry, Clip, Participant, Sentence, SentenceSet, Study, Trial


@admin.register(Study)
class StudyAdmin(admin.ModelAdmin):
    list_display = ["slug", "title", "is_open", "design", "familiarisation_trials", "language", "created_at"]
    list_filter = ["is_open", "design", "language"]
    search_fields = ["slug", "title"]
    readonly_fields = ["language"]  # set by the import and the dashboard, which refuse a change after answers


@admin.register(SentenceSet)
class SentenceSetAdmin(admin.ModelAdmin):
    list_display = ["name", "study", "real_condition", "imported_at"]
    list_filter = ["study"]


@admin.register(Sentence)
class SentenceAdmin(admin.ModelAdmin):
    list_display = ["key", "study", "practice", "catch_answer", "position", "text"]
    list_filter = ["study", "practice", "catch_answer"]
    search_fields = ["key", "text"]


@admin.register(Clip)
class ClipAdmin(admin.ModelAdmin):
    list_display = ["token", "sentence", "condition", "size_bytes", "duration_s"]
    list_filter = ["condition", "sentence__study"]
    readonly_fields = ["token"]


class TrialInline(admin.TabularInline):
    model = Trial
    extra = 0
    fields = ["index", "clip", "familiarisation", "response", "reaction_time_ms", "played_to_end", "answered_at"]
    readonly_fields = fields


@admin.register(Participant)
class ParticipantAdmin(admin.ModelAdmin):
    list_display = ["public_id", "study", "prolific_pid", "latin_square_row", "started_at", "completed_at",
                    "screened_out_at"]
    list_filter = ["study"]
    search_fields = ["public_id", "prolific_pid"]
    readonly_fields = ["public_id", "seed"]
    inlines = [TrialInline]


@admin.register(Trial)
class TrialAdmin(admin.ModelAdmin):
    list_display = ["participant", "index", "clip", "familiarisation", "response", "reaction_time_ms"]
    list_filter = ["familiarisation", "response", "participant__study"]


@admin.register(AuditEntry)
class AuditEntryAdmin(admin.ModelAdmin):
    list_display = ["at", "actor", "action", "study_slug", "detail"]
    readonly_fields = ["at", "actor", "action", "study_slug", "detail"]

    def has_change_permission(self, request, obj=None):
        return False
