import argparse
from pathlib import Path

from django.core.exceptions import ValidationError
from django.core.management.base import BaseCommand, CommandError

from evaluation.study.bundles import BundleError
from evaluation.study.language import study_languages
from evaluation.study.models import Study
from evaluation.study.services import InvalidInput, study_check_language, study_import_bundle, study_update

# option -> Study field; the dashboard's settings form sets the same fields
SETTINGS = {"catch_failures": "catch_failures", "straight_lining": "exclude_straight_lining",
            "rushing_rt_ms": "rushing_rt_ms", "rushing_share": "rushing_share", "sound_check": "sound_check",
            "screen_out_url": "screen_out_redirect_url", "screen_out_code": "screen_out_code",
            "question": "question_text", "language": "language", "no_preference": "allow_no_preference",
            "post_screening": "mushra_post_screening", "reference_threshold": "mushra_reference_threshold",
            "reference_share": "mushra_reference_share"}


class Command(BaseCommand):
    help = ("Add a study bundle (zip of manifest.json and clips) to a study, creating the study if new (closed "
            "unless --open); the options set the study's exclusion rules and sound check, as the dashboard does.")

    def add_arguments(self, parser):
        parser.add_argument("bundle", type=Path, help="the study bundle, a .zip")
        parser.add_argument("--study", required=True, help="the study's slug (its URL is /s/SLUG/)")
        parser.add_argument("--open", action="store_true", help="open the study to participants")
        parser.add_argument("--replace", action="store_true",
                            help="replace the study's sentence sets (refused once it has participants)")
        rules = parser.add_argument_group("exclusion rules and sound check (unset: the study keeps its settings)")
        rules.add_argument("--catch-failures", type=int, metavar="N",
                           help=f"catch failures tolerated (default {_default('catch_failures')}: any excludes)")
        rules.add_argument("--straight-lining", action=argparse.BooleanOptionalAction, default=None, dest="straight_lining",
                           help="exclude (or keep, --no-straight-lining) the same answer on every analysed trial")
        rules.add_argument("--rushing-rt-ms", type=int, metavar="MS",
                           help=f"answers faster than MS after the clip's end are rushed "
                                f"(default {_default('rushing_rt_ms')}; 0: rule off)")
        rules.add_argument("--rushing-share", type=float, metavar="F",
                           help=f"more than this share of rushed answers excludes (default {_default('rushing_share')})")
        rules.add_argument("--sound-check", action=argparse.BooleanOptionalAction, default=None, dest="sound_check",
                           help="the sound check before the first trial (default on), or --no-sound-check")
        rules.add_argument("--screen-out-url", metavar="URL", help="where a failed sound check sends participants")
        rules.add_argument("--screen-out-code", metavar="CODE", help="the code a failed sound check shows")
        paradigm = parser.add_argument_group("the paradigm's settings (bundle format 3; docs/study.md)")
        paradigm.add_argument("--question", metavar="TEXT", help="the question each trial asks (blank: the paradigm's)")
        paradigm.add_argument("--language", metavar="CODE",
                              help=f"the participant pages' language, one of {', '.join(study_languages())} "
                                   f"(default {_default('language')}; fixed once participants have answered)")
        paradigm.add_argument("--no-preference", action=argparse.BooleanOptionalAction, default=None,
                              dest="no_preference", help="A/B: offer \"No preference\" (default off)")
        paradigm.add_argument("--post-screening", action=argparse.BooleanOptionalAction, default=None,
                              dest="post_screening", help="MUSHRA: the BS.1534 post-screening (default on)")
        paradigm.add_argument("--reference-threshold", type=float, metavar="SCORE",
                              help=f"MUSHRA: the hidden reference's lowest accepted rating "
                                   f"(default {_default('mushra_reference_threshold')})")
        paradigm.add_argument("--reference-share", type=float, metavar="F",
                              help=f"MUSHRA: the share of pages it may fall below that "
                                   f"(default {_default('mushra_reference_share')})")

    def handle(self, *args, bundle: Path, study: str, open: bool, replace: bool, **options):
        if not bundle.is_file():
            raise CommandError(f"{bundle}: no such file")
        changes = {field: options[option] for option, field in SETTINGS.items() if options.get(option) is not None}
        try:
            Study(**changes).clean_fields(exclude=[f.name for f in Study._meta.fields if f.name not in changes])
        except ValidationError as exc:  # checked first: a refused setting leaves nothing imported
            raise CommandError(f"{bundle}: refused: {'; '.join(f'{k}: {v[0]}' for k, v in exc.message_dict.items())}")
        try:
            if "language" in changes:  # refused before the import too: a study answered in one language keeps it
                study_check_language(Study.objects.filter(slug=study).first(), changes["language"])
            sentence_set = study_import_bundle(slug=study, zip_path=bundle, open_study=open, source_filename=bundle.name,
                                               replace=replace)
            s = study_update(sentence_set.study, **changes) if changes else sentence_set.study
        except (BundleError, InvalidInput) as exc:
            raise CommandError(f"{bundle}: refused: {exc}") from None
        n = sentence_set.sentences.filter(catch_answer="").count()
        practice = sentence_set.sentences.filter(practice=True).count()
        catch = sentence_set.sentences.exclude(catch_answer="").count()
        self.stdout.write(f"study {s.slug}: added {sentence_set.name!r}: {n} sentences ({practice} practice) x "
                          f"{len(sentence_set.conditions)} conditions {sentence_set.conditions}, {catch} catch trials, "
                          f"paradigm {s.paradigm}; "
                          f"study is {'open' if s.is_open else 'closed'}; participants enter at /s/{s.slug}/")
        self.stdout.write(f"  exclusion: catch failures tolerated {s.catch_failures}, straight-lining "
                          f"{'excluded' if s.exclude_straight_lining else 'kept'}, rushing "
                          + (f"under {s.rushing_rt_ms} ms on more than {s.rushing_share:.0%} of trials"
                             if s.rushing_rt_ms else "off")
                          + f"; sound check {'on' if s.sound_check else 'off'}; language {s.language}")


def _default(field: str):
    return Study._meta.get_field(field).default
