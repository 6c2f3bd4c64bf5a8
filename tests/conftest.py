"""Shared fixtures. Small data only, made here by the tests themselves."""
from __future__ import annotations

import os

import pytest

# Tests share two cores with everything else: keep torch from oversubscribing them.
os.environ.setdefault("OMP_NUM_THREADS", "2")
