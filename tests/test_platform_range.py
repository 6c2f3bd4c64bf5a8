"""Clips are served with HTTP Range support (browsers stream and seek video with it): 206 and the
exact bytes asked for, 416 outside the file, the whole file without a Range header."""
from __future__ import annotations

import pytest

from evaluation.study.models import Clip
from platform_helpers import make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


@pytest.fixture
def clip(make_study):
    make_study("range", 1)
    return Clip.objects.first()


def body(response) -> bytes:
    return b"".join(response.streaming_content)


def test_the_whole_clip_without_a_range(client, clip):
    data = clip.path.read_bytes()
    r = client.get(f"/clip/{clip.token}/")
    assert r.status_code == 200 and r["Accept-Ranges"] == "bytes" and r["Content-Length"] == str(len(data))
    assert body(r) == data


@pytest.mark.parametrize("header, start, end", [
    ("bytes=0-99", 0, 99),
    ("bytes=100-", 100, None),
    ("bytes=-50", -50, None),
    ("bytes=10-999999999", 10, None),
])
def test_a_range_gets_206_and_exactly_those_bytes(client, clip, header, start, end):
    data = clip.path.read_bytes()
    expected = data[start:] if end is None else data[start:end + 1]
    first = start if start >= 0 else len(data) + start
    r = client.get(f"/clip/{clip.token}/", HTTP_RANGE=header)
    assert r.status_code == 206
    assert body(r) == expected
    assert r["Content-Length"] == str(len(expected))
    assert r["Content-Range"] == f"bytes {first}-{first + len(expected) - 1}/{len(data)}"


def test_a_range_past_the_end_gets_416(client, clip):
    size = clip.path.stat().st_size
    r = client.get(f"/clip/{clip.token}/", HTTP_RANGE=f"bytes={size}-")
    assert r.status_code == 416 and r["Content-Range"] == f"bytes */{size}"


def test_head_gives_the_size_without_the_body(client, clip):
    r = client.head(f"/clip/{clip.token}/")
    assert r.status_code == 200 and r["Content-Length"] == str(clip.path.stat().st_size)


def test_an_unknown_token_is_404(client, clip):
    assert client.get("/clip/" + "0" * 32 + "/").status_code == 404
