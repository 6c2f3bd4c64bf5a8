from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from evaluation.study.backup import BackupError, restore


class Command(BaseCommand):
    help = ("Restore a folder written by `backup`: checks every file's SHA-256, puts the clips back, then the "
            "database in one transaction; refused if the site's database holds data, unless --replace. "
            "Stop the server first.")

    def add_arguments(self, parser):
        parser.add_argument("folder", type=Path, help="a backup folder")
        parser.add_argument("--replace", action="store_true", help="overwrite a database that already holds data")

    def handle(self, *args, folder: Path, replace: bool, **options):
        try:
            manifest = restore(folder, replace=replace, progress=options["verbosity"] > 0)
        except BackupError as exc:
            raise CommandError(str(exc)) from None
        rows = manifest["rows"]
        self.stdout.write(f"restored {folder} (taken {manifest['created_at']}): {sum(rows.values())} rows in "
                          f"{len(rows)} tables, as counted when it was taken; {len(manifest['clips'])} clips")
