"""The client's address as login throttling sees it, behind as many trusted proxies as the settings say."""
from __future__ import annotations

from django.conf import settings
from django.http import HttpRequest


def client_ip(request: HttpRequest) -> str:
    """REMOTE_ADDR, or, behind ``TRUSTED_PROXY_COUNT`` proxies, the address the outermost one saw.

    Each proxy appends the address it received the request from to X-Forwarded-For, so the client is the
    entry that many places from the right; entries further left are whatever the client chose to send.
    """
    count = settings.TRUSTED_PROXY_COUNT
    forwarded = [a.strip() for a in request.META.get("HTTP_X_FORWARDED_FOR", "").split(",") if a.strip()]
    if count and len(forwarded) >= count:
        return forwarded[-count]
    return request.META.get("REMOTE_ADDR", "")
