from django.apps import AppConfig


class StudyConfig(AppConfig):
    """Stimuli, participants and their responses, results and export of the perceptual study."""

    name = "evaluation.study"
    label = "study"
    verbose_name = "Perceptual study"
    default_auto_field = "django.db.models.BigAutoField"
