import os
import sys

from django.conf import settings
from django.core.management import call_command
from django.core.management.base import BaseCommand, CommandError


class Command(BaseCommand):
    help = ("Production server: migrate, collect static files, then run gunicorn (static files by whitenoise, "
            "clips through the Range view).")

    def add_arguments(self, parser):
        parser.add_argument("--bind", default="127.0.0.1:8000", help="address:port (default 127.0.0.1:8000)")
        parser.add_argument("--workers", type=int, default=min(8, 2 * (os.cpu_count() or 1) + 1),
                            help="gunicorn worker processes (default 2 x CPUs + 1, at most 8)")
        parser.add_argument("--threads", type=int, default=4, help="threads per worker (default 4)")

    def handle(self, *args, bind: str, workers: int, threads: int, **options):
        if workers < 1 or threads < 1:
            raise CommandError(f"--workers={workers} and --threads={threads} must be at least 1")
        if settings.DEBUG:
            self.stderr.write("warning: DEBUG is on; never serve the public like this")
        call_command("migrate", interactive=False, verbosity=0)
        call_command("collectstatic", interactive=False, verbosity=0)
        engine = settings.DATABASES["default"]["ENGINE"].rsplit(".", 1)[-1]
        self.stdout.write(f"serving on http://{bind}/ ({workers} workers x {threads} threads, database {engine}, "
                          f"data in {settings.DATA_DIR}); participants at /s/<slug>/, experimenters at /dashboard/")
        self.stdout.flush()
        argv = [sys.executable, "-m", "gunicorn", "evaluation.wsgi:application", "--bind", bind,
                "--chdir", str(settings.BASE_DIR), "--workers", str(workers), "--threads", str(threads), "--worker-class", "gthread",
                "--access-logfile", "-" if options["verbosity"] > 1 else "/dev/null",
                "--error-logfile", "-", "--timeout", "60", "--graceful-timeout", "10"]
        os.execv(sys.executable, argv)
