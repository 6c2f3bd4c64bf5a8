"""Experimenter pages under /dashboard/ (staff only): studies, settings, uploads, live counts, exports."""
from __future__ import annotations

import io
import os
import tempfile
import zipfile
from pathlib import Path

from django import forms
from django.conf import settings
from django.contrib import messages
from django.contrib.admin.views.decorators import staff_member_required
from django.http import Http404, HttpRequest, HttpResponse
from django.shortcuts import get_object_or_404, redirect, render
from django.views.decorators.http import require_GET, require_http_methods, require_POST

from . import selectors, services
from .bundles import BundleError
from .export import PARADIGM_FILES, results_files
from .language import language_choices
from .paradigms import REAL_OR_SYNTHESISED
from .models import AuditEntry, Participant, Study

CONTENT_TYPES = {".csv": "text/csv; charset=utf-8", ".png": "image/png", ".svg": "image/svg+xml"}


class CreateStudyForm(forms.Form):
    slug = forms.SlugField(max_length=50, help_text="Lower-case letters, digits and hyphens; the study's URL /s/<slug>/.")
    title = forms.CharField(max_length=200)


class StudySettingsForm(forms.ModelForm):
    completion_redirect_url = forms.URLField(required=False, assume_scheme="https", label="Completion redirect URL",
                                             help_text=Study._meta.get_field("completion_redirect_url").help_text)
    screen_out_redirect_url = forms.URLField(required=False, assume_scheme="https", label="Screen-out redirect URL",
                                             help_text=Study._meta.get_field("screen_out_redirect_url").help_text)

    class Meta:
        model = Study
        fields = ["title", "design", "familiarisation_trials", "completion_redirect_url", "catch_failures",
                  "exclude_straight_lining", "rushing_rt_ms", "rushing_share", "sound_check",
                  "screen_out_redirect_url", "screen_out_code", "language", "question_text", "consent_text",
                  "instructions_text", "allow_no_preference", "mushra_post_screening", "mushra_reference_threshold",
                  "mushra_reference_share"]
        widgets = {"consent_text": forms.Textarea(attrs={"rows": 5}),
                   "instructions_text": forms.Textarea(attrs={"rows": 4})}

    # settings only some paradigms have: A/B and MUSHRA plan their own trials, MUSHRA takes no catch trials
    ONLY = {"design": ("real-or-synthesised", "acr", "acr-hr"), "allow_no_preference": ("ab",),
            "catch_failures": ("real-or-synthesised", "acr", "acr-hr", "ab"), "mushra_post_screening": ("mushra",),
            "mushra_reference_threshold": ("mushra",), "mushra_reference_share": ("mushra",)}

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.fields["language"].widget = forms.Select(choices=language_choices())
        self.fields["language"].required = False  # a form sent without it keeps the study's
        for name, paradigms in self.ONLY.items():
            if self.instance.paradigm not in paradigms:
                del self.fields[name]
        for name in ("question_text", "consent_text", "instructions_text"):
            self.fields[name].widget.attrs["placeholder"] = getattr(self.instance, name.removesuffix("_text"))()


    def clean_language(self) -> str:
        return self.cleaned_data["language"] or self.instance.language


class PlanningForm(forms.Form):
    half_width = forms.FloatField(min_value=0.5, max_value=49, initial=5, label="Half-width (points)",
                                  help_text="The 95% interval half-width you want for each condition, in percentage points.")


class UploadForm(forms.Form):
    bundle = forms.FileField(help_text="A study bundle: a zip of manifest.json and the MP4 clips it names.")


@staff_member_required
@require_http_methods(["GET", "POST"])
def index(request: HttpRequest) -> HttpResponse:
    form = CreateStudyForm(request.POST or None)
    if request.method == "POST" and form.is_valid():
        try:
            study = services.study_create(slug=form.cleaned_data["slug"].lower(), title=form.cleaned_data["title"])
        except services.InvalidInput as exc:
            form.add_error(None, str(exc))
        else:
            messages.success(request, f"Study {study.slug} created. Upload a sentence set, then open it.")
            return redirect("dashboard:study", slug=study.slug)
    studies = Study.objects.all()
    return render(request, "dashboard/index.html", {"studies": studies, "form": form})


@staff_member_required
@require_http_methods(["GET", "POST"])
def study_detail(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    settings_form = StudySettingsForm(instance=study)
    upload_form = UploadForm()
    if request.method == "POST":
        action = request.POST.get("action")
        if action in ("open", "close"):
            try:
                services.study_set_open(study, action == "open")
                messages.success(request, f"Study {study.slug} is now {'open' if study.is_open else 'closed'}.")
            except services.InvalidInput as exc:
                messages.error(request, str(exc))
            return redirect("dashboard:study", slug=slug)
        if action == "settings":
            settings_form = StudySettingsForm(request.POST, instance=Study.objects.get(pk=study.pk))
            if settings_form.is_valid():
                try:
                    services.study_update(study, **settings_form.cleaned_data)
                except services.InvalidInput as exc:  # a rule across fields, e.g. a language fixed by answers
                    settings_form.add_error(None, str(exc))
                else:
                    messages.success(request, "Settings saved.")
                    return redirect("dashboard:study", slug=slug)
        elif action == "upload":
            upload_form = UploadForm(request.POST, request.FILES)
            if upload_form.is_valid():
                error = _import_upload(study, request.FILES["bundle"])
                if error is None:
                    messages.success(request, f"Sentence set {request.FILES['bundle'].name} imported.")
                    return redirect("dashboard:study", slug=slug)
                upload_form.add_error("bundle", error)
        else:
            return HttpResponse(f"unknown action {action!r}", status=400, content_type="text/plain")
    planning_form = PlanningForm(request.GET if "half_width" in request.GET else None)
    half_width = planning_form.cleaned_data["half_width"] if planning_form.is_valid() else 5.0
    return render(request, "dashboard/study.html", {
        "study": study, "settings_form": settings_form, "upload_form": upload_form,
        "planning_form": planning_form if planning_form.is_bound else PlanningForm(initial={"half_width": half_width}),
        "analysis": selectors.study_analysis(study, half_width=half_width / 100)
        if study.paradigm == REAL_OR_SYNTHESISED else None,
        "paradigm_analysis": selectors.study_paradigm_analysis(study) if study.paradigm != REAL_OR_SYNTHESISED else None,
        "sentence_sets": study.sentence_sets.all(), "summary": selectors.study_summary(study),
        "participants": study.participants.all()[:500], "result_files": PARADIGM_FILES[study.paradigm],
        "audit": AuditEntry.objects.filter(study_slug=study.slug)[:20]})


def _import_upload(study: Study, uploaded) -> str | None:
    """Import an uploaded bundle; the refusal's message, or None when imported."""
    if uploaded.size > settings.MAX_BUNDLE_BYTES:
        return f"the bundle is {uploaded.size / 2**20:.1f} MiB, more than the limit of {settings.MAX_BUNDLE_BYTES / 2**20:.0f} MiB"
    media = Path(settings.MEDIA_ROOT)
    media.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".upload-", suffix=".zip", dir=media)
    try:
        with os.fdopen(fd, "wb") as f:
            for chunk in uploaded.chunks():
                f.write(chunk)
        services.study_import_bundle(slug=study.slug, zip_path=tmp, source_filename=uploaded.name)
    except BundleError as exc:
        return str(exc)
    finally:
        os.unlink(tmp)
    return None


@staff_member_required
@require_GET
def live(request: HttpRequest, slug: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    return render(request, "dashboard/_live.html", {"study": study, "summary": selectors.study_summary(study)})


@staff_member_required
@require_GET
def result_file(request: HttpRequest, slug: str, name: str) -> HttpResponse:
    study = get_object_or_404(Study, slug=slug)
    if name == "results.zip":
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for fname, data in results_files(study).items():
                z.writestr(f"{study.slug}/{fname}", data)
        response = HttpResponse(buf.getvalue(), content_type="application/zip")
    elif name in PARADIGM_FILES[study.paradigm]:
        response = HttpResponse(results_files(study)[name], content_type=CONTENT_TYPES[Path(name).suffix])
    else:
        raise Http404(f"no result file {name!r}")
    response["Content-Disposition"] = f'attachment; filename="{study.slug}-{name}"'
    return response


@staff_member_required
@require_POST
def participant_delete(request: HttpRequest, slug: str, public_id: str) -> HttpResponse:
    participant = get_object_or_404(Participant, study__slug=slug, public_id=public_id)
    reason = request.POST.get("reason", "").strip()[:200] or "consent withdrawn"
    n = services.participant_delete(participant=participant, actor=request.user.get_username(), reason=reason)
    messages.success(request, f"Participant {participant} and their {n} responses deleted; the deletion is logged.")
    return redirect("dashboard:study", slug=slug)
