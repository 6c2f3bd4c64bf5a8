from pathlib import Path

from django.core.management.base import BaseCommand, CommandError

from evaluation.study.bundles import BundleError
from evaluation.study.services import InvalidInput, study_import_bundle


class Command(BaseCommand):
    help = "Add a study bundle (zip of manifest.json and clips) to a study, creating the study if new (closed unless --open)."

    def add_arguments(self, parser):
        parser.add_argument("bundle", type=Path, help="the study bundle, a .zip")
        parser.add_argument("--study", required=True, help="the study's slug (its URL is /s/SLUG/)")
        parser.add_argument("--open", action="store_true", help="open the study to participants")
        parser.add_argument("--replace", action="store_true",
                            help="replace the study's sentence sets (refused once it has participants)")

    def handle(self, *args, bundle: Path, study: str, open: bool, replace: bool, **options):
        if not bundle.is_file():
            raise CommandError(f"{bundle}: no such file")
        try:
            sentence_set = study_import_bundle(slug=study, zip_path=bundle, open_study=open, source_filename=bundle.name,
                                               replace=replace)
        except (BundleError, InvalidInput) as exc:
            raise CommandError(f"{bundle}: refused: {exc}") from None
        s = sentence_set.study
        n = sentence_set.sentences.count()
        practice = sentence_set.sentences.filter(practice=True).count()
        self.stdout.write(f"study {s.slug}: added {sentence_set.name!r}: {n} sentences ({practice} practice) x "
                          f"{len(sentence_set.conditions)} conditions {sentence_set.conditions}; "
                          f"study is {'open' if s.is_open else 'closed'}; participants enter at /s/{s.slug}/")
