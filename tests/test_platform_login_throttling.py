"""Login throttling (django-axes) on the site's one login form, the admin's, which the dashboard uses: after
LOGIN_FAILURE_LIMIT (5) wrong passwords for a user from an address (the fifth is answered with the lockout),
that pair is refused, the right password included, with a 429 page that says so; a success resets the count; `manage.py
axes_reset_username` unlocks from the command line."""
from __future__ import annotations

import pytest
from django.contrib.auth import get_user_model
from django.core.management import call_command

pytestmark = pytest.mark.django_db
LOGIN = "/admin/login/?next=/dashboard/"


@pytest.fixture
def ada():
    return get_user_model().objects.create_user("ada", password="lovelace-1843", is_staff=True)


def log_in(client, password, username="ada", **extra):
    return client.post(LOGIN, {"username": username, "password": password}, **extra)


def test_the_dashboard_sends_experimenters_to_the_throttled_login(client):
    assert client.get("/dashboard/").url == LOGIN


def test_it_refuses_the_right_password_after_five_wrong_ones(client, ada):
    for _ in range(4):
        reply = log_in(client, "wrong")
        assert reply.status_code == 200 and b"Please enter the correct username and password" in reply.content
    assert log_in(client, "wrong").status_code == 429
    locked = log_in(client, "lovelace-1843")
    assert locked.status_code == 429
    page = locked.content.decode()
    assert "Too many failed logins" in page and "After 5 wrong passwords" in page and "<strong>ada</strong>" in page
    assert "0:30:00" in page and locked["Retry-After"] == "1800"
    assert "Content-Security-Policy" in locked
    assert client.get("/dashboard/").status_code == 302  # not logged in


def test_a_success_resets_the_count(client, ada):
    for _ in range(4):
        log_in(client, "wrong")
    assert log_in(client, "lovelace-1843").url == "/dashboard/"
    client.logout()
    for _ in range(4):
        log_in(client, "wrong")
    assert log_in(client, "lovelace-1843").url == "/dashboard/"


def test_only_that_user_from_that_address_is_locked(client, ada):
    get_user_model().objects.create_user("bob", password="babbage-1822", is_staff=True)
    for _ in range(5):
        log_in(client, "wrong", REMOTE_ADDR="10.0.0.1")
    assert log_in(client, "lovelace-1843", REMOTE_ADDR="10.0.0.1").status_code == 429
    assert log_in(client, "babbage-1822", username="bob", REMOTE_ADDR="10.0.0.1").url == "/dashboard/"
    client.logout()
    assert log_in(client, "lovelace-1843", REMOTE_ADDR="10.0.0.2").url == "/dashboard/"


def test_the_experimenter_unlocks_from_the_command_line(client, ada, capsys):
    for _ in range(6):
        log_in(client, "wrong")
    assert log_in(client, "lovelace-1843").status_code == 429
    call_command("axes_reset_username", "ada")
    assert "attempts removed" in capsys.readouterr().out
    assert log_in(client, "lovelace-1843").url == "/dashboard/"


def test_behind_a_proxy_the_address_it_saw_is_the_one_counted(client, ada, settings):
    settings.TRUSTED_PROXY_COUNT = 1
    for _ in range(5):
        log_in(client, "wrong", HTTP_X_FORWARDED_FOR="203.0.113.7")
    assert log_in(client, "lovelace-1843", HTTP_X_FORWARDED_FOR="203.0.113.7").status_code == 429
    # what the client itself puts in front of the proxy's entry changes nothing
    assert log_in(client, "lovelace-1843", HTTP_X_FORWARDED_FOR="198.51.100.1, 203.0.113.7").status_code == 429
    assert log_in(client, "lovelace-1843", HTTP_X_FORWARDED_FOR="198.51.100.1").url == "/dashboard/"
