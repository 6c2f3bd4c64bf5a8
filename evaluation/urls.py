"""Site URLs: participants at /s/<slug>/, clips at /clip/<token>/, experimenters at /dashboard/, admin."""
from django.contrib import admin
from django.urls import include, path
from django.views.generic import RedirectView

from evaluation.study.urls import dashboard_patterns, participant_patterns

urlpatterns = [
    path("", RedirectView.as_view(url="/dashboard/", permanent=False)),
    path("", include(participant_patterns)),
    path("dashboard/", include(dashboard_patterns)),
    path("admin/", admin.site.urls),
]
