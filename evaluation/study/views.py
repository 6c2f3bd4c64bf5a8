"""Participant pages (consent, sound check, instructions, trials, completion or screen-out) and the clip
view with Range support.

Views are thin: they read the request, call a service or selector, and render. A participant is
known by the signed session (one entry per study) or, for recruitment services, by PROLIFIC_PID. Every
participant page speaks its study's language (``participant_page``), whatever the browser asks; the answers
it sends are the canonical codes in every language.
"""
from __future__ import annotations

import functools
import re

from django.conf import settings
from django.http import Http404, HttpRequest, HttpResponse, StreamingHttpResponse
from django.shortcuts import get_object_or_404, redirect, render
from django.urls import reverse
from django.utils import translation
from django.utils.translation import gettext, gettext_lazy, pgettext_lazy
from django.views.decorators.cache import never_cache
from django.views.decorators.http import require_GET, require_http_methods, require_safe

from . import selectors, services
from .models import Clip, Participant, Study
from .paradigms import AB, ACR, ACR_HR, ACR_LABELS, MUSHRA, NO_PREFERENCE, REAL_OR_SYNTHESISED

ANSWERS = {  # (stored value, button label in the page's language) of each single-answer paradigm's buttons
    REAL_OR_SYNTHESISED: [("real", pgettext_lazy("answer", "Real")),
                          ("synthesised", pgettext_lazy("answer", "Synthesised"))],
    ACR: [(str(5 - i), gettext_lazy(label)) for i, label in enumerate(ACR_LABELS)],
    ACR_HR: [(str(5 - i), gettext_lazy(label)) for i, label in enumerate(ACR_LABELS)],
    AB: [("A", pgettext_lazy("the first video of a pair", "A")),
         ("B", pgettext_lazy("the second video of a pair", "B"))],
}
NO_PREFERENCE_LABEL = pgettext_lazy("answer", "No preference")


def answer_buttons(answers: list[tuple[str, str]]) -> list[tuple[str, str, str]]:
    """``(value, label, key)``: each button's shortcut is the first character of its label that no earlier
    button took, so the keys follow the labels in every language; ACR's are its scores, 5 to 1."""
    taken: set[str] = set()
    buttons = []
    for value, label in answers:
        label = str(label)
        key = value if value.isdigit() else next(
            (c for c in label.lower() if c.isalnum() and c not in taken), value.lower())
        taken.add(key)
        buttons.append((value, label, key))
    return buttons


def script_strings() -> dict[str, str]:
    """What trial.js and soundcheck.js say, in the page's language: rendered as ``data-*`` attributes of the
    status line (study/_strings.html), since the content security policy allows no inline script;
    ``%(video)s`` is the video's name."""
    return {
        "playing": gettext("%(video)s is playing…"),
        "paused": gettext("%(video)s is paused. Press Resume to go on."),
        "ended": gettext("%(video)s has ended."),
        "answers-enabled": gettext("The answers are now enabled."),
        "play-other": gettext("Now play the other video to its end."),
        "move-sliders": gettext("Move every slider to rate its video."),
        "rate-it": gettext("Its slider is now enabled: rate it with the arrow keys or by dragging."),
        "press-next": gettext("Press Next when you are happy with your ratings."),
        "resume": gettext("▶ Resume"),
        "replay": gettext("↻ Replay"),
        "could-not-start": gettext("The video could not start (%(error)s). Press Play again."),
        "could-not-load": gettext("A video could not be loaded. Please reload the page."),
        "no-audio": gettext("This browser cannot play sounds; please use another browser."),
        "listen": gettext("Listen…"),
        "play-again": gettext("Play again"),
        "how-many": gettext("How many tones did you hear?"),
    }


def participant_page(view):
    """A participant page's view, called with the study of the URL's slug, in the study's language."""
    @functools.wraps(view)
    def in_study_language(request: HttpRequest, slug: str) -> HttpResponse:
        study = get_object_or_404(Study, slug=slug)
        with translation.override(study.language):
            response = view(request, study)
        response["Content-Language"] = study.language
        return response
    return in_study_language


RECRUITMENT_PARAMS = {"PROLIFIC_PID": "prolific_pid", "STUDY_ID": "recruitment_study_id",
                      "SESSION_ID": "recruitment_session_id"}


def _message(request, title: str, text: str, status: int) -> HttpResponse:
    return render(request, "study/message.html", {"title": title, "text": text}, status=status)


def _closed(request, study: Study) -> HttpResponse:
    return _message(request, gettext("This study is closed"),
                    gettext("“%(title)s” is not taking participants or responses at the moment. Thank you for your "
                            "interest.") % {"title": study.title}, 403)


def _session_participant(request, study: Study) -> Participant | None:
    public_id = request.session.get("participants", {}).get(study.slug)
    if not public_id:
        return None
    return Participant.objects.filter(study=study, public_id=public_id).first()


def _where(study: Study, participant: Participant) -> str:
    """The page this participant belongs on now."""
    if participant.screened_out_at:
        return "study:screened_out"
    if participant.completed_at:
        return "study:done"
    if selectors.participant_needs_sound_check(study, participant):
        return "study:sound_check"
    return "study:trial"


def _remember(request, participant: Participant) -> None:
    known = dict(request.session.get("participants", {}))
    known[participant.study.slug] = participant.public_id
    request.session["participants"] = known


@never_cache
@require_http_methods(["GET", "POST"])
@participant_page
def study_entry(request: HttpRequest, study: Study) -> HttpResponse:
    source = request.POST if request.method == "POST" else request.GET
    recruitment = {field: source.get(param, "").strip() for param, field in RECRUITMENT_PARAMS.items()}
    participant = _session_participant(request, study)
    if participant is None and recruitment["prolific_pid"]:
        participant = study.participants.filter(prolific_pid=recruitment["prolific_pid"]).first()
    if participant is not None:
        _remember(request, participant)
        return redirect(_where(study, participant), slug=study.slug)
    if not study.is_open:
        return _closed(request, study)
    if request.method == "GET":
        return render(request, "study/consent.html", {"study": study, "recruitment": {
            param: recruitment[field] for param, field in RECRUITMENT_PARAMS.items() if recruitment[field]}})
    if request.POST.get("consent") != "yes":
        return _message(request, gettext("Consent needed"),
                        gettext("You can only take part after agreeing to the consent statement."), 400)
    try:
        participant = services.participant_start(
            study=study, user_agent=request.headers.get("User-Agent", ""), **recruitment)
    except services.StudyClosed:
        return _closed(request, study)
    except services.InvalidInput as exc:
        return _message(request, gettext("Cannot start the study"), str(exc), 400)
    _remember(request, participant)
    where = _where(study, participant)
    return redirect("study:instructions" if where == "study:trial" else where, slug=study.slug)


@never_cache
@require_http_methods(["GET", "POST"])
@participant_page
def sound_check(request: HttpRequest, study: Study) -> HttpResponse:
    """Tones made in the browser; the participant types how many they heard. Two failures screen them out."""
    participant = _session_participant(request, study)
    if participant is None:
        return redirect("study:entry", slug=study.slug)
    if _where(study, participant) != "study:sound_check":
        return redirect(_where(study, participant), slug=study.slug)
    if not study.is_open:
        return _closed(request, study)
    error, status = "", 200
    if request.method == "POST":
        try:
            result = services.participant_sound_check(participant=participant, heard=request.POST.get("heard", ""))
        except services.StudyClosed:
            return _closed(request, study)
        except services.InvalidInput as exc:
            error, status = str(exc), 400
        else:
            if result.passed:
                return redirect("study:instructions", slug=study.slug)
            if result.screened_out:
                return redirect("study:screened_out", slug=study.slug)
            error = gettext("That was not the number of tones played. Please check that your sound is on, "
                            "then listen again.")
    return render(request, "study/sound_check.html", {
        "study": study, "error": error, "attempt": participant.sound_check_failures + 1,
        "attempts": services.SOUND_CHECK_ATTEMPTS, "tones": services.sound_check_tones(participant),
        "strings": script_strings()}, status=status)


@never_cache
@require_GET
@participant_page
def screened_out(request: HttpRequest, study: Study) -> HttpResponse:
    participant = _session_participant(request, study)
    if participant is None:
        return redirect("study:entry", slug=study.slug)
    if not participant.screened_out_at:
        return redirect(_where(study, participant), slug=study.slug)
    redirect_url = study.screen_out_redirect_url.replace("{code}", study.screen_out_code)
    return render(request, "study/screened_out.html", {"study": study, "redirect_url": redirect_url})


@never_cache
@require_GET
@participant_page
def instructions(request: HttpRequest, study: Study) -> HttpResponse:
    participant = _session_participant(request, study)
    if participant is None:
        return redirect("study:entry", slug=study.slug)
    if _where(study, participant) != "study:trial":
        return redirect(_where(study, participant), slug=study.slug)
    answered, total = selectors.participant_progress(participant)
    return render(request, "study/instructions.html", {
        "study": study, "total": total, "answered": answered, "pages": study.paradigm in (AB, MUSHRA),
        "familiarisation": participant.trials.filter(familiarisation=True).values("page").distinct().count()})


@never_cache
@require_http_methods(["GET", "POST"])
@participant_page
def trial(request: HttpRequest, study: Study) -> HttpResponse:
    participant = _session_participant(request, study)
    if participant is None:
        return redirect("study:entry", slug=study.slug)
    if _where(study, participant) not in ("study:trial", "study:done"):
        return redirect(_where(study, participant), slug=study.slug)
    if request.method == "POST":
        return _answer(request, study, participant)
    current = selectors.participant_current_trial(participant)
    if current is None:
        return redirect("study:done", slug=study.slug)
    if not study.is_open:
        return _closed(request, study)
    answered, total = selectors.participant_progress(participant)
    answers = ANSWERS.get(study.paradigm, [])
    if study.paradigm == AB and study.allow_no_preference:
        answers = [*answers, (NO_PREFERENCE, NO_PREFERENCE_LABEL)]
    context = {"study": study, "trial": current, "number": current.page + 1, "total": total, "answered": answered,
               "question": study.question(), "answers": answer_buttons(answers), "strings": script_strings()}
    services.trial_present(current)
    if study.paradigm == MUSHRA:
        page = selectors.participant_page(participant, current.page)
        reference = current.clip.sentence.clips.get(condition=services.REFERENCE_CONDITION)
        context["items"] = [{"letter": chr(ord("A") + i), "index": t.index + 1,
                             "url": reverse("study:clip", args=[t.clip.token])} for i, t in enumerate(page)]
        context["reference_url"] = reverse("study:clip", args=[reference.token])
        return render(request, "study/trial_mushra.html", context)
    if study.paradigm == AB:
        context["clips"] = [("A", reverse("study:clip", args=[current.clip.token])),
                            ("B", reverse("study:clip", args=[current.clip_b.token]))]
        return render(request, "study/trial_ab.html", context)
    context["clip_url"] = reverse("study:clip", args=[current.clip.token])
    return render(request, "study/trial.html", context)


def _answer(request: HttpRequest, study: Study, participant: Participant) -> HttpResponse:
    where = "page" if study.paradigm == MUSHRA else "index"
    try:
        index = int(request.POST.get(where, "")) - 1
        rt = request.POST.get("rt_ms", "")
        reaction_time_ms = int(rt) if rt != "" else None
    except ValueError:
        return _message(request, gettext("Answer not understood"),
                        gettext("%(where)s and rt_ms must be whole numbers, got %(index)r and %(rt)r") % {
                            "where": where, "index": request.POST.get(where, "")[:20],
                            "rt": request.POST.get("rt_ms", "")[:20]}, 400)
    try:
        if study.paradigm == MUSHRA:
            ratings = {}
            for name, value in request.POST.items():
                if name.startswith("rating-"):
                    if not name[7:].isdigit():
                        raise services.InvalidInput(gettext("rating field %(name)r must be rating-<trial number>")
                                                    % {"name": name[:40]})
                    ratings[int(name[7:]) - 1] = value
            answer = services.page_answer(participant=participant, page=index, ratings=ratings,
                                          reaction_time_ms=reaction_time_ms,
                                          played_to_end=request.POST.get("played") == "1")
        else:
            answer = services.trial_answer(
                participant=participant, index=index, response=request.POST.get("response", ""),
                reaction_time_ms=reaction_time_ms, played_to_end=request.POST.get("played") == "1")
    except services.StudyClosed:
        return _closed(request, study)
    except services.InvalidInput as exc:
        return _message(request, gettext("Answer not accepted"), str(exc), 400)
    return redirect("study:done" if answer.completed else "study:trial", slug=study.slug)


@never_cache
@require_GET
@participant_page
def done(request: HttpRequest, study: Study) -> HttpResponse:
    participant = _session_participant(request, study)
    if participant is None:
        return redirect("study:entry", slug=study.slug)
    if participant.completed_at is None:
        return redirect(_where(study, participant), slug=study.slug)
    redirect_url = study.completion_redirect_url.replace("{code}", participant.completion_code)
    return render(request, "study/done.html", {"study": study, "participant": participant,
                                               "redirect_url": redirect_url})


# ---------------------------------------------------------------------------------------------- clips
RANGE = re.compile(r"^bytes=(\d*)-(\d*)$")


@require_safe
def clip(request: HttpRequest, token: str) -> HttpResponse:
    """A clip by its opaque token, with single-range ``Range: bytes=a-b`` support (206 / 416).

    With ``CLIP_ACCEL_REDIRECT`` set, the answer is an empty one naming the file for the front server
    (``X-Accel-Redirect: /protected-clips/<token>.mp4``), which sends the bytes and the ranges itself.
    """
    clip = Clip.objects.filter(token=token).first()
    headers = {"Accept-Ranges": "bytes", "Cache-Control": "private, max-age=3600",
               "X-Content-Type-Options": "nosniff"}
    if clip is not None and settings.CLIP_ACCEL_REDIRECT:
        # no stat here: the clips may live on storage that only the front server mounts
        response = HttpResponse(content_type="video/mp4", headers=headers)
        response["X-Accel-Redirect"] = f"{settings.CLIP_ACCEL_REDIRECT}{clip.path.name}"
        return response
    if clip is None or not clip.path.is_file():
        raise Http404("no such clip")
    size = clip.path.stat().st_size
    header = request.headers.get("Range", "").strip()
    match = RANGE.match(header) if header else None
    if header and header.startswith("bytes=") and match is None:
        match = None  # several ranges, or malformed: answer with the whole file, as RFC 9110 allows
    if match is None or (match.group(1) == match.group(2) == ""):
        response = StreamingHttpResponse(_file_range(clip.path, 0, size), content_type="video/mp4")
        response["Content-Length"] = str(size)
        for k, v in headers.items():
            response[k] = v
        return response
    first, last = match.groups()
    if first == "":  # the final N bytes
        length = min(int(last), size)
        start, end = size - length, size - 1
    else:
        start = int(first)
        end = min(int(last), size - 1) if last else size - 1
    if start >= size or end < start or size == 0:
        response = HttpResponse(status=416)
        response["Content-Range"] = f"bytes */{size}"
        for k, v in headers.items():
            response[k] = v
        return response
    response = StreamingHttpResponse(_file_range(clip.path, start, end - start + 1), status=206,
                                     content_type="video/mp4")
    response["Content-Length"] = str(end - start + 1)
    response["Content-Range"] = f"bytes {start}-{end}/{size}"
    for k, v in headers.items():
        response[k] = v
    return response


def _file_range(path, start: int, length: int, block: int = 64 * 1024):
    with open(path, "rb") as f:
        f.seek(start)
        while length > 0:
            chunk = f.read(min(block, length))
            if not chunk:
                break
            length -= len(chunk)
            yield chunk
