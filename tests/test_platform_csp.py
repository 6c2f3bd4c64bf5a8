"""The content security policy (django-csp) on every page, participant, dashboard, admin and lockout alike:
scripts, styles, media and images from the site only, no inline script or style, no plugins, never framed.
The pages themselves carry no inline script, style or event handler, so the policy costs them nothing
(the browser test checks that no violation is reported while they run)."""
from __future__ import annotations

import re

import pytest
from django.contrib.auth import get_user_model

from platform_helpers import make_study, media_root  # noqa: F401
from test_platform_participant_pages import answer, current, start

pytestmark = pytest.mark.django_db
POLICY = {
    "default-src": "'self'", "script-src": "'self'", "style-src": "'self'", "img-src": "'self'",
    "media-src": "'self'", "connect-src": "'self'", "font-src": "'self'", "object-src": "'none'",
    "frame-src": "'none'", "frame-ancestors": "'none'", "base-uri": "'self'", "form-action": "'self'",
}
INLINE = [
    (re.compile(r"<script(?![^>]*\bsrc=)[^>]*>", re.I), "an inline <script>"),
    (re.compile(r"<style\b", re.I), "a <style> element"),
    (re.compile(r"\sstyle=", re.I), "a style attribute"),
    (re.compile(r"\son[a-z]+=", re.I), "an event-handler attribute"),
    (re.compile(r"javascript:", re.I), "a javascript: URL"),
]


def assert_under_the_policy(reply, path: str):
    header = reply.get("Content-Security-Policy")
    assert header, f"{path}: no Content-Security-Policy header"
    directives = dict(part.strip().split(" ", 1) for part in header.split(";") if part.strip())
    assert directives == POLICY, f"{path}: {header}"
    html = reply.content.decode()
    for pattern, what in INLINE:
        found = pattern.search(html)
        assert found is None, f"{path} has {what}: {html[max(0, found.start() - 60):found.end() + 60]!r}"


def test_every_participant_page_is_served_under_the_policy(client, make_study):
    make_study("csp", 1, familiarisation=1)
    for path in ("/s/csp/", "/s/nothing-here/"):
        assert_under_the_policy(client.get(path), path)
    start(client, "csp")
    assert_under_the_policy(client.get("/s/csp/instructions/"), "/s/csp/instructions/")
    for k in range(1, 4):
        number, _, clip, _ = current(client, "csp")
        assert_under_the_policy(client.get("/s/csp/trial/"), f"trial {k}")
        answer(client, "csp", number)
    assert_under_the_policy(client.get("/s/csp/done/"), "/s/csp/done/")
    assert client.get(clip)["Content-Security-Policy"]  # the clips too


def test_every_dashboard_and_admin_page_is_served_under_the_policy(client, make_study):
    make_study("csp", 1)
    assert_under_the_policy(client.get("/admin/login/?next=/dashboard/"), "/admin/login/")
    user = get_user_model().objects.create_superuser("ada", password="lovelace-1843")
    client.force_login(user)
    for path in ("/dashboard/", "/dashboard/csp/", "/dashboard/csp/live/", "/admin/", "/admin/study/study/",
                 "/admin/study/study/add/", "/admin/study/participant/", "/admin/auth/user/",
                 f"/admin/auth/user/{user.pk}/change/", "/admin/axes/accessattempt/"):
        reply = client.get(path)
        assert reply.status_code == 200, path
        assert_under_the_policy(reply, path)


def test_the_lockout_page_is_served_under_the_policy(client):
    get_user_model().objects.create_user("ada", password="lovelace-1843", is_staff=True)
    for _ in range(5):
        reply = client.post("/admin/login/", {"username": "ada", "password": "wrong"})
    assert reply.status_code == 429
    assert_under_the_policy(reply, "lockout")
