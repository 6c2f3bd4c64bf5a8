from django.urls import path

from . import dashboard, views

participant_patterns = ([
    path("s/<slug:slug>/", views.study_entry, name="entry"),
    path("s/<slug:slug>/sound-check/", views.sound_check, name="sound_check"),
    path("s/<slug:slug>/screened-out/", views.screened_out, name="screened_out"),
    path("s/<slug:slug>/instructions/", views.instructions, name="instructions"),
    path("s/<slug:slug>/trial/", views.trial, name="trial"),
    path("s/<slug:slug>/done/", views.done, name="done"),
    path("clip/<str:token>/", views.clip, name="clip"),
], "study")

dashboard_patterns = ([
    path("", dashboard.index, name="index"),
    path("<slug:slug>/", dashboard.study_detail, name="study"),
    path("<slug:slug>/live/", dashboard.live, name="live"),
    path("<slug:slug>/results/<str:name>", dashboard.result_file, name="result"),
    path("<slug:slug>/participants/<str:public_id>/delete/", dashboard.participant_delete, name="participant_delete"),
], "dashboard")
