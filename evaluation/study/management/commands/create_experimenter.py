import os
import secrets

from django.contrib.auth import get_user_model
from django.contrib.auth.models import Permission
from django.core.management.base import BaseCommand, CommandError


class Command(BaseCommand):
    help = ("Create or update a staff account for the dashboard and the study's models in the admin; the password comes from EXPERIMENTER_PASSWORD "
            "if set, otherwise one is generated and printed once.")

    def add_arguments(self, parser):
        parser.add_argument("username")

    def handle(self, *args, username: str, **options):
        if not username.strip():
            raise CommandError("username must not be empty")
        password = os.environ.get("EXPERIMENTER_PASSWORD") or ""
        generated = not password
        if generated:
            password = secrets.token_urlsafe(12)
        user, created = get_user_model().objects.get_or_create(username=username)
        user.is_staff = True
        user.is_active = True
        user.set_password(password)
        user.save()
        # every model of the study in the admin, nothing of the site's own accounts
        user.user_permissions.set(Permission.objects.filter(content_type__app_label="study"))
        self.stdout.write(f"{'created' if created else 'updated'} experimenter {username!r} (staff); "
                          "log in at /dashboard/")
        if generated:
            self.stdout.write(f"password: {password}")
        else:
            self.stdout.write("password: from EXPERIMENTER_PASSWORD")
