from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from evaluation.study.backup import BackupError, backup


class Command(BaseCommand):
    help = ("Write a consistent copy of the database (SQLite's online backup API, or pg_dump) with the clips and "
            "their manifest into a new folder OUT, while the site keeps serving; OUT appears only when complete.")

    def add_arguments(self, parser):
        parser.add_argument("out", type=Path, help="the backup folder to create (refused if it exists)")

    def handle(self, *args, out: Path, **options):
        try:
            manifest = backup(out, progress=options["verbosity"] > 0)
        except BackupError as exc:
            raise CommandError(str(exc)) from None
        rows = manifest["rows"]
        self.stdout.write(f"backup {out}: {manifest['engine']} database {manifest['database']} at {manifest['created_at']}, "
                          f"{sum(rows.values())} rows in {len(rows)} tables "
                          f"(study_trial {rows.get('study_trial', 0)}, study_participant {rows.get('study_participant', 0)}), "
                          f"{manifest['answers']} answers, "
                          f"{len(manifest['clips'])} clips")
