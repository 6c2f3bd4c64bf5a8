"""Settings of the perceptual study site, read from the environment (healthchecks style).

A fresh checkout runs with no variables set: SQLite under ``work/site/``, DEBUG off, a secret key made
once and kept in ``work/site/secret_key``. Variables:

DEBUG                 "1"/"true" for development only (never on a public server)
SECRET_KEY            the signing key; without it, the key file in DATA_DIR (made on first use)
DATA_DIR              where the database, uploaded clips and collected static files live
DATABASE_URL          postgres://USER:PASSWORD@HOST:PORT/NAME (``?host=/socket/dir`` for a socket), or
                      sqlite:///relative/to/the/project.sqlite3, sqlite:////absolute/path.sqlite3;
                      unset: SQLite in DATA_DIR
CLIP_ACCEL_REDIRECT   e.g. /protected-clips/: the front server's internal location over DATA_DIR/media/clips/;
                      clips are then answered with X-Accel-Redirect (nginx sends the bytes, not Python)
ALLOWED_HOSTS         comma-separated host names (default: localhost, 127.0.0.1, ::1)
CSRF_TRUSTED_ORIGINS  comma-separated origins, e.g. https://study.example.org
SECURE_COOKIES        "1" when served over HTTPS
MAX_BUNDLE_MB         largest sentence-set upload (default 500)
"""
from __future__ import annotations

import os
import re
import secrets
from datetime import timedelta
from pathlib import Path
from urllib.parse import quote, urlsplit

import dj_database_url
from django.core.exceptions import ImproperlyConfigured

BASE_DIR = Path(__file__).resolve().parent.parent


def env_bool(name: str, default: bool) -> bool:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    if value.lower() in ("1", "true", "yes", "on"):
        return True
    if value.lower() in ("0", "false", "no", "off"):
        return False
    raise ImproperlyConfigured(f"{name}={value!r} must be one of 1, true, yes, on, 0, false, no, off")


def env_int(name: str, default: int, *, minimum: int = 0) -> int:
    value = os.environ.get(name)
    if value is None or value == "":
        return default
    try:
        number = int(value)
    except ValueError:
        raise ImproperlyConfigured(f"{name}={value!r} must be an integer") from None
    if number < minimum:
        raise ImproperlyConfigured(f"{name}={number} must be at least {minimum}")
    return number


def env_list(name: str, default: list[str]) -> list[str]:
    value = os.environ.get(name)
    if value is None or value.strip() == "":
        return default
    return [item.strip() for item in value.split(",") if item.strip()]


# WAL: readers never wait for the writer. IMMEDIATE: a transaction takes the write lock when it begins, so
# two participants never deadlock upgrading a read lock; the busy timeout makes the second one wait instead
# of failing with "database is locked".
SQLITE_OPTIONS = {"init_command": "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;",
                  "transaction_mode": "IMMEDIATE", "timeout": 30}


def database_from_url(url: str) -> dict:
    """Django DATABASES entry for a DATABASE_URL, read by dj-database-url.

    ``postgres://user:password@host:port/name``, or ``postgres://user@/name?host=/socket/dir&port=N`` for a
    Unix socket (libpq's form, kept as Django's HOST and PORT); ``sqlite:///path`` (relative to the project)
    or ``sqlite:////absolute/path``, always with :data:`SQLITE_OPTIONS`.
    """
    scheme = urlsplit(url).scheme
    if scheme not in ("postgres", "postgresql", "sqlite"):
        raise ImproperlyConfigured(f"DATABASE_URL scheme {scheme!r} is not supported (use postgres:// or sqlite:///)")
    try:
        db = dj_database_url.parse(url, conn_max_age=60, conn_health_checks=True)
    except ValueError as exc:
        raise ImproperlyConfigured(f"DATABASE_URL is not a valid URL (its password never printed): {exc}") from None
    if db.get("NAME") in (None, "", ":memory:"):
        example = "sqlite:////path/db.sqlite3" if scheme == "sqlite" else "postgres://user@host/NAME"
        raise ImproperlyConfigured(f"DATABASE_URL names no database ({example})")
    options = db.pop("OPTIONS", {})
    if scheme == "sqlite":
        return {**db, "NAME": BASE_DIR / db["NAME"], "OPTIONS": {**SQLITE_OPTIONS, **options}}
    db["HOST"] = str(options.pop("host", db["HOST"]))
    db["PORT"] = str(options.pop("port", db["PORT"]))
    return {**db, "OPTIONS": options} if options else db


DEBUG = env_bool("DEBUG", False)
DATA_DIR = Path(os.environ.get("DATA_DIR") or BASE_DIR / "work" / "site").resolve()


def _secret_key() -> str:
    key = os.environ.get("SECRET_KEY")
    if key:
        return key
    if DEBUG:
        return "development-only-key-never-used-with-debug-off"
    # Outside development a key is never a constant: made once, kept beside the data it signs for.
    path = DATA_DIR / "secret_key"
    if not path.exists():
        DATA_DIR.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_urlsafe(50))
    return path.read_text().strip()


SECRET_KEY = _secret_key()
ALLOWED_HOSTS = env_list("ALLOWED_HOSTS", ["localhost", "127.0.0.1", "[::1]"])
CSRF_TRUSTED_ORIGINS = env_list("CSRF_TRUSTED_ORIGINS", [])

INSTALLED_APPS = [
    "django.contrib.admin",
    "django.contrib.auth",
    "django.contrib.contenttypes",
    "django.contrib.sessions",
    "django.contrib.messages",
    "django.contrib.staticfiles",
    "evaluation.study",
]

MIDDLEWARE = [
    "django.middleware.security.SecurityMiddleware",
    "whitenoise.middleware.WhiteNoiseMiddleware",
    "django.contrib.sessions.middleware.SessionMiddleware",
    "django.middleware.common.CommonMiddleware",
    "django.middleware.csrf.CsrfViewMiddleware",
    "django.contrib.auth.middleware.AuthenticationMiddleware",
    "django.contrib.messages.middleware.MessageMiddleware",
    "django.middleware.clickjacking.XFrameOptionsMiddleware",
]

ROOT_URLCONF = "evaluation.urls"
WSGI_APPLICATION = "evaluation.wsgi.application"

TEMPLATES = [
    {
        "BACKEND": "django.template.backends.django.DjangoTemplates",
        "DIRS": [BASE_DIR / "templates"],
        "APP_DIRS": True,
        "OPTIONS": {
            "context_processors": [
                "django.template.context_processors.request",
                "django.contrib.auth.context_processors.auth",
                "django.contrib.messages.context_processors.messages",
            ],
        },
    },
]

DATABASES = {"default": database_from_url(os.environ.get("DATABASE_URL") or f"sqlite:///{quote(str(DATA_DIR / 'db.sqlite3'))}")}

DEFAULT_AUTO_FIELD = "django.db.models.BigAutoField"

# Participants are anonymous: their session lives in a signed cookie, so no session table to write.
SESSION_ENGINE = "django.contrib.sessions.backends.signed_cookies"
SESSION_COOKIE_AGE = 60 * 60 * 24 * 30
SESSION_COOKIE_HTTPONLY = True
SESSION_COOKIE_SECURE = CSRF_COOKIE_SECURE = env_bool("SECURE_COOKIES", False)

LOGIN_URL = "/admin/login/"

LANGUAGE_CODE = "en-gb"  # the dashboard's; each study's participant pages speak the study's language
TIME_ZONE = "UTC"
USE_I18N = True
LOCALE_PATHS = [BASE_DIR / "evaluation" / "locale"]  # the participant pages' catalogues (docs/study.md)
USE_TZ = True

STATIC_URL = "/static/"
STATICFILES_DIRS = [BASE_DIR / "static"]
STATIC_ROOT = DATA_DIR / "static"
STATIC_ROOT.mkdir(parents=True, exist_ok=True)  # whitenoise warns on every request without it
MEDIA_ROOT = DATA_DIR / "media"
CLIP_ACCEL_REDIRECT = os.environ.get("CLIP_ACCEL_REDIRECT", "")
if CLIP_ACCEL_REDIRECT and not (CLIP_ACCEL_REDIRECT.startswith("/") and CLIP_ACCEL_REDIRECT.endswith("/")):
    raise ImproperlyConfigured(f"CLIP_ACCEL_REDIRECT={CLIP_ACCEL_REDIRECT!r} must be a location path that "
                               "starts and ends with / (e.g. /protected-clips/)")
STORAGES = {
    "default": {"BACKEND": "django.core.files.storage.FileSystemStorage"},
    "staticfiles": {
        # compressed, not hashed: pages work before collectstatic has run (tests, a first start)
        "BACKEND": "whitenoise.storage.CompressedStaticFilesStorage"
    },
}

MAX_BUNDLE_BYTES = env_int("MAX_BUNDLE_MB", 500, minimum=1) * 1024 * 1024
DATA_UPLOAD_MAX_MEMORY_SIZE = 2_621_440
FILE_UPLOAD_MAX_MEMORY_SIZE = 2_621_440

LOGGING = {
    "version": 1,
    "disable_existing_loggers": False,
    "handlers": {"console": {"class": "logging.StreamHandler"}},
    "loggers": {"evaluation": {"handlers": ["console"], "level": "INFO"}},
}


# ---- Deployment and security: TLS behind a proxy, login throttling, content security policy -------------
# (issue 16; docs/deployment.md lists the production environment)
#
# SECURE_SSL_REDIRECT             "1": plain-HTTP requests are redirected to HTTPS
# SECURE_HSTS_SECONDS             Strict-Transport-Security max-age, seconds (default 0: no header)
# SECURE_HSTS_INCLUDE_SUBDOMAINS  "1": the HSTS header covers subdomains too
# SECURE_HSTS_PRELOAD             "1": the HSTS header carries "preload"
# SECURE_PROXY_SSL_HEADER         the header a TLS proxy sets, e.g. X-Forwarded-Proto: a request whose header
#                                 says "https" is secure (set it only when the proxy always sets or strips it)
# TRUSTED_PROXY_COUNT             proxies in front that append to X-Forwarded-For (default 0: the client is
#                                 REMOTE_ADDR); login throttling counts failures per user and client address
# LOGIN_FAILURE_LIMIT             failed logins for a user from an address before they are refused (default 5)
# LOGIN_COOLOFF_MINUTES           how long they are refused, correct password included (default 30)


def env_proxy_ssl_header(name: str) -> tuple[str, str] | None:
    """``X-Forwarded-Proto`` -> ``("HTTP_X_FORWARDED_PROTO", "https")``: Django's form of a trusted header."""
    value = os.environ.get(name, "").strip()
    if not value:
        return None
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9-]*", value):
        raise ImproperlyConfigured(f"{name}={value!r} must be a header name such as X-Forwarded-Proto "
                                   "(letters, digits and hyphens; the value trusted is always https)")
    return "HTTP_" + value.upper().replace("-", "_"), "https"


SECURE_SSL_REDIRECT = env_bool("SECURE_SSL_REDIRECT", False)
SECURE_HSTS_SECONDS = env_int("SECURE_HSTS_SECONDS", 0)
SECURE_HSTS_INCLUDE_SUBDOMAINS = env_bool("SECURE_HSTS_INCLUDE_SUBDOMAINS", False)
SECURE_HSTS_PRELOAD = env_bool("SECURE_HSTS_PRELOAD", False)
SECURE_PROXY_SSL_HEADER = env_proxy_ssl_header("SECURE_PROXY_SSL_HEADER")
TRUSTED_PROXY_COUNT = env_int("TRUSTED_PROXY_COUNT", 0)

# django-axes: every authenticate() call (the admin's login form, which the dashboard uses) goes through
# its backend; failures are counted in the database per (username, client address).
INSTALLED_APPS += ["axes", "csp"]
AUTHENTICATION_BACKENDS = ["axes.backends.AxesStandaloneBackend", "django.contrib.auth.backends.ModelBackend"]
# the policy wraps every response, the lockout page included; axes turns a refused login into that page
MIDDLEWARE.insert(MIDDLEWARE.index("django.middleware.security.SecurityMiddleware") + 1, "csp.middleware.CSPMiddleware")
MIDDLEWARE.append("axes.middleware.AxesMiddleware")
AXES_FAILURE_LIMIT = env_int("LOGIN_FAILURE_LIMIT", 5, minimum=1)
AXES_COOLOFF_TIME = timedelta(minutes=env_int("LOGIN_COOLOFF_MINUTES", 30, minimum=1))
AXES_LOCKOUT_PARAMETERS = [["username", "ip_address"]]
AXES_RESET_ON_SUCCESS = True
AXES_LOCKOUT_TEMPLATE = "login_locked.html"
AXES_CLIENT_IP_CALLABLE = "evaluation.security.client_ip"
AXES_ENABLE_RETRY_AFTER_HEADER = True

# django-csp: the site's own scripts, styles, media and images only; no inline script or style, no
# plugins, never inside a frame (Django 6 ships the same as django.middleware.csp; this site is on 5.2).
CONTENT_SECURITY_POLICY = {
    "DIRECTIVES": {
        "default-src": ["'self'"],
        "script-src": ["'self'"],
        "style-src": ["'self'"],
        "img-src": ["'self'"],
        "media-src": ["'self'"],
        "connect-src": ["'self'"],
        "font-src": ["'self'"],
        "object-src": ["'none'"],
        "frame-src": ["'none'"],
        "frame-ancestors": ["'none'"],
        "base-uri": ["'self'"],
        "form-action": ["'self'"],
    },
}
