"""With CLIP_ACCEL_REDIRECT set, the clip view sends no clip bytes: an empty answer whose X-Accel-Redirect
names the opaque file for nginx's internal location; an unknown token is still a 404."""
from __future__ import annotations

import pytest

from evaluation.study.models import Clip
from platform_helpers import make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


@pytest.fixture
def clip(make_study, settings):
    make_study("accel", 1)
    settings.CLIP_ACCEL_REDIRECT = "/protected-clips/"
    return Clip.objects.first()


@pytest.mark.parametrize("headers", [{}, {"HTTP_RANGE": "bytes=100-"}])
def test_a_clip_is_handed_to_the_front_server_with_no_body(client, clip, headers):
    r = client.get(f"/clip/{clip.token}/", **headers)
    assert r.status_code == 200 and r.content == b""
    assert r["X-Accel-Redirect"] == f"/protected-clips/{clip.token}.mp4"
    assert r["Content-Type"] == "video/mp4" and r["X-Content-Type-Options"] == "nosniff"
    # the name stays opaque: nothing of the sentence or the condition in it
    assert clip.condition not in r["X-Accel-Redirect"] and clip.sentence.key not in r["X-Accel-Redirect"]


def test_an_unknown_token_is_still_404(client, clip):
    r = client.get("/clip/" + "0" * 32 + "/")
    assert r.status_code == 404 and "X-Accel-Redirect" not in r


def test_without_the_setting_python_sends_the_bytes(client, clip, settings):
    settings.CLIP_ACCEL_REDIRECT = ""
    r = client.get(f"/clip/{clip.token}/")
    assert "X-Accel-Redirect" not in r and b"".join(r.streaming_content) == clip.path.read_bytes()
