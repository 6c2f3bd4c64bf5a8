"""`manage.py serve` is the production server: it migrates, collects the static files, and runs
gunicorn, which serves pages, static files (whitenoise, compressed) and clips with Range support."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from net import free_port, http_get as get, wait_for_port
from platform_helpers import manifest_for, write_bundle

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow


def test_serve_runs_gunicorn_with_static_files_and_clips(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "DEBUG")}
    env |= {"DATA_DIR": str(tmp_path / "site"), "SECRET_KEY": "serve-test", "ALLOWED_HOSTS": "127.0.0.1"}
    subprocess.run([sys.executable, "manage.py", "migrate", "-v", "0"], cwd=ROOT, env=env, check=True)
    subprocess.run([sys.executable, "manage.py", "import_sentence_set", str(write_bundle(tmp_path / "b.zip", manifest_for(1))),
                    "--study", "live", "--open"], cwd=ROOT, env=env, check=True, capture_output=True)
    port = free_port()
    server = subprocess.Popen([sys.executable, "manage.py", "serve", "--bind", f"127.0.0.1:{port}", "--workers", "1",
                               "--threads", "2"], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, start_new_session=True)
    try:
        banner = server.stdout.readline()
        assert f"serving on http://127.0.0.1:{port}/" in banner and "database sqlite3" in banner
        wait_for_port(port, timeout=20)
        status, headers, body = get(port, "/s/live/")
        assert status == 200 and b"Before you start" in body
        status, headers, body = get(port, "/static/study/site.css", {"Accept-Encoding": "gzip"})
        assert status == 200 and headers.get("Content-Encoding") == "gzip"  # whitenoise, precompressed
        assert (tmp_path / "site" / "static" / "study" / "trial.js").exists()  # collectstatic ran
        clip = next((tmp_path / "site" / "media" / "clips").iterdir())
        status, headers, body = get(port, f"/clip/{clip.stem}/", {"Range": "bytes=5-24"})
        assert status == 206 and body == clip.read_bytes()[5:25]
        assert headers["Content-Range"] == f"bytes 5-24/{clip.stat().st_size}"
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(20)
