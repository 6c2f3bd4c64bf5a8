"""With CLIP_ACCEL_REDIRECT set, the clip view sends no clip bytes: an empty answer whose X-Accel-Redirect
names the opaque file for nginx's internal location; an unknown token is still a 404. Behind a real nginx
the participant gets the bytes and the ranges, and the files themselves are not reachable by name."""
from __future__ import annotations

from pathlib import Path

import pytest

from evaluation.study.models import Clip
from net import http_get as get
from platform_helpers import make_study, media_root  # noqa: F401
from platform_nginx import nginx_binary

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


@pytest.mark.slow
@pytest.mark.skipif(nginx_binary() is None, reason="no nginx binary (apt-get install -y nginx-light)")
def test_nginx_sends_the_clip_the_app_names_and_hides_the_files():
    from platform_loadtest import study_site

    with study_site("sqlite", 1, "nginx", workers=1, threads=2, max_inflight=8, clip_seconds=0.4) as (base, env, _, _):
        port = int(base.rsplit(":", 1)[1])
        clip = next((Path(env["DATA_DIR"]) / "media" / "clips").iterdir())
        data = clip.read_bytes()
        status, headers, body = get(port, f"/clip/{clip.stem}/")
        assert status == 200 and body == data and "X-Accel-Redirect" not in headers
        assert headers["Content-Type"] == "video/mp4" and headers["X-Content-Type-Options"] == "nosniff"
        assert "ETag" in headers and "Last-Modified" in headers  # nginx's own file answer, not Python's stream
        status, headers, body = get(port, f"/clip/{clip.stem}/", {"Range": "bytes=5-24"})
        assert status == 206 and body == data[5:25] and headers["Content-Range"] == f"bytes 5-24/{len(data)}"
        assert get(port, f"/protected-clips/{clip.name}")[0] == 404  # internal: only the app's redirect reaches it
        assert get(port, "/clip/" + "0" * 32 + "/")[0] == 404

