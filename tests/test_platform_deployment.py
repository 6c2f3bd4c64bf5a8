"""Deployment settings from the environment: TLS redirect, HSTS and the TLS proxy's header, each refused
when malformed; under the production environment that docs/deployment.md lists, `manage.py check
--deploy` reports nothing."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from django.core.exceptions import ImproperlyConfigured

from evaluation import settings as site_settings
from test_platform_settings import django_eval

ROOT = Path(__file__).resolve().parent.parent


def production_environment() -> dict[str, str]:
    """The NAME=value lines of the block that starts "# the production environment" in docs/deployment.md."""
    doc = (ROOT / "docs" / "deployment.md").read_text()
    block = re.search(r"```sh\n# the production environment\n(.*?)```", doc, re.S)
    assert block, "docs/deployment.md lost its production environment block"
    env = dict(re.findall(r"^(?:export )?([A-Z_]+)=(\S*)", block.group(1), re.M))
    assert {"SECURE_SSL_REDIRECT", "SECURE_HSTS_SECONDS", "SECURE_PROXY_SSL_HEADER"} <= set(env)
    return env


def check_deploy(env: dict) -> str:
    run = django_eval(env, "from django.core.management import call_command;"
                           "call_command('check', deploy=True, fail_level='WARNING')")
    return run.stdout + run.stderr


def test_check_deploy_is_clean_under_the_documented_production_environment(tmp_path):
    env = production_environment() | {"DATA_DIR": str(tmp_path)}
    assert "System check identified no issues" in check_deploy(env)


def test_without_them_check_deploy_asks_for_hsts_and_the_redirect(tmp_path):
    report = check_deploy({"DATA_DIR": str(tmp_path)})
    assert "security.W004" in report and "security.W008" in report


def test_malformed_values_are_refused_with_their_name(monkeypatch, tmp_path):
    monkeypatch.setenv("SECURE_PROXY_SSL_HEADER", "X-Forwarded-Proto: https")
    with pytest.raises(ImproperlyConfigured, match=r"SECURE_PROXY_SSL_HEADER='X-Forwarded-Proto: https' must be a header name"):
        site_settings.env_proxy_ssl_header("SECURE_PROXY_SSL_HEADER")
    monkeypatch.setenv("SECURE_PROXY_SSL_HEADER", "HTTP_X_FORWARDED_PROTO")
    with pytest.raises(ImproperlyConfigured, match="must be a header name"):
        site_settings.env_proxy_ssl_header("SECURE_PROXY_SSL_HEADER")
    monkeypatch.setenv("SECURE_PROXY_SSL_HEADER", "X-Forwarded-Proto")
    assert site_settings.env_proxy_ssl_header("SECURE_PROXY_SSL_HEADER") == ("HTTP_X_FORWARDED_PROTO", "https")
    run = django_eval({"DATA_DIR": str(tmp_path), "SECURE_HSTS_SECONDS": "1y"}, "from django.conf import settings; settings.DEBUG")
    assert run.returncode != 0 and "SECURE_HSTS_SECONDS='1y' must be an integer" in run.stderr
    run = django_eval({"DATA_DIR": str(tmp_path), "SECURE_SSL_REDIRECT": "always"}, "from django.conf import settings; settings.DEBUG")
    assert run.returncode != 0 and "SECURE_SSL_REDIRECT='always' must be one of" in run.stderr


@pytest.mark.django_db
def test_behind_the_proxy_https_requests_are_served_with_hsts_and_plain_ones_redirected(client, settings):
    settings.SECURE_SSL_REDIRECT = True
    settings.SECURE_HSTS_SECONDS = 31536000
    settings.SECURE_PROXY_SSL_HEADER = ("HTTP_X_FORWARDED_PROTO", "https")
    plain = client.get("/admin/login/")
    assert plain.status_code == 301 and plain["Location"] == "https://testserver/admin/login/"
    secure = client.get("/admin/login/", HTTP_X_FORWARDED_PROTO="https")
    assert secure.status_code == 200 and secure["Strict-Transport-Security"] == "max-age=31536000"
