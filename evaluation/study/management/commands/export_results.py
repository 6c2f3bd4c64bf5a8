from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from evaluation.study.export import export_results
from evaluation.study.models import Study
from evaluation.study.selectors import study_summary


class Command(BaseCommand):
    help = "Write a study's responses.csv, per-sentence and per-condition aggregates, tests and Figure 2 into a folder."

    def add_arguments(self, parser):
        parser.add_argument("study", help="the study's slug")
        parser.add_argument("--out", type=Path, required=True, help="folder to write into (created if missing)")

    def handle(self, *args, study: str, out: Path, **options):
        found = Study.objects.filter(slug=study).first()
        if found is None:
            known = ", ".join(Study.objects.values_list("slug", flat=True)) or "none"
            raise CommandError(f"no study {study!r} (studies: {known})")
        paths = export_results(found, out)
        summary = study_summary(found)
        self.stdout.write(f"study {found.slug}: {summary.participants} participants ({summary.completed} finished), "
                          f"{summary.responses} responses, {summary.analysed} analysed")
        for path in paths:
            self.stdout.write(f"  wrote {path}")
