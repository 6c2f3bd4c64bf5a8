"""A throw-away nginx in front of the study site, configured as docs/capacity.md deploys it: pages and
answers proxied to gunicorn, clips sent by nginx itself from the app's X-Accel-Redirect (an ``internal``
location, so the files are not reachable by name), and at most ``max_inflight`` requests in the app at
once: the rest are answered 503 with Retry-After at once instead of queueing until they time out."""
from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

ACCEL_LOCATION = "/protected-clips/"
# both proxied locations: keep-alive to the app, the client's host and scheme passed on
PROXY = """\
            proxy_pass http://study_app;
            proxy_http_version 1.1;
            proxy_set_header Connection "";
            proxy_set_header Host $host;
            proxy_set_header X-Forwarded-Proto $scheme;
            proxy_set_header X-Forwarded-For $proxy_add_x_forwarded_for;"""


def nginx_binary() -> str | None:
    return shutil.which("nginx") or next((p for p in ("/usr/sbin/nginx",) if os.access(p, os.X_OK)), None)


def nginx_config(*, port: int, app_port: int, clips_dir: Path, root: Path, max_inflight: int = 64,
                 retry_after_s: int = 2) -> str:
    """The whole nginx.conf: the ``server`` block is the one docs/capacity.md shows."""
    temp = "\n".join(f"    {kind}_temp_path {root}/{kind};" for kind in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    return f"""{"user root;" if os.geteuid() == 0 else ""}
worker_processes 1;
pid {root}/nginx.pid;
error_log {root}/error.log warn;
events {{ worker_connections 8192; }}
http {{
    access_log off;
{temp}
    types {{ video/mp4 mp4; text/html html; }}
    sendfile on;
    upstream study_app {{
        server 127.0.0.1:{app_port};
        keepalive 64;
        keepalive_timeout 1s;  # below gunicorn's --keep-alive (2 s): nginx never reuses a connection being closed
    }}
    # the requests in the app at this moment; clips counted apart, since nginx's sending of the file
    # (to a slow phone, say) holds the slot of the request that the app answered long ago
    limit_conn_zone $server_name zone=study_app:1m;
    limit_conn_zone $server_name zone=study_clips:1m;

    server {{
        listen 127.0.0.1:{port};
        server_name study;
        location / {{
            limit_conn study_app {max_inflight};
            limit_conn_status 503;
{PROXY}
        }}
        location /clip/ {{
            limit_conn study_clips {4 * max_inflight};
            limit_conn_status 503;
{PROXY}
        }}
        # CLIP_ACCEL_REDIRECT={ACCEL_LOCATION}: the app names the file, nginx sends it (and its ranges)
        location {ACCEL_LOCATION} {{
            internal;
            alias {clips_dir}/;
            add_header X-Content-Type-Options nosniff;
        }}
        error_page 503 @busy;
        location @busy {{
            add_header Retry-After {retry_after_s} always;
            return 503 "The study is busy; please try again in a moment.\\n";
        }}
    }}
}}
"""


@contextlib.contextmanager
def temporary_nginx(*, port: int, app_port: int, clips_dir: Path, max_inflight: int = 64):
    """Run nginx on 127.0.0.1:``port`` in front of the app on ``app_port``; yields its pid."""
    binary = nginx_binary()
    if binary is None:
        raise RuntimeError("no nginx binary (apt-get install -y nginx-light)")
    root = Path(tempfile.mkdtemp(prefix="nginx-"))
    conf = root / "nginx.conf"
    conf.write_text(nginx_config(port=port, app_port=app_port, clips_dir=Path(clips_dir), root=root,
                                 max_inflight=max_inflight))
    server = subprocess.Popen([binary, "-c", str(conf), "-p", str(root), "-g", "daemon off;"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        for _ in range(100):
            if server.poll() is not None:
                raise RuntimeError(f"nginx did not start: {server.stderr.read().decode()[-2000:]}")
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.05)
        yield server.pid
    finally:
        server.terminate()
        server.wait(20)
        shutil.rmtree(root, ignore_errors=True)
