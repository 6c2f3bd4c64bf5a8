"""Waiting on a page's state under a content security policy without 'unsafe-eval'.

Playwright's ``page.wait_for_function`` compiles its predicate inside the page, which the site's policy
refuses (EvalError); ``page.evaluate`` runs through the DevTools protocol, which the policy leaves alone.
"""
from __future__ import annotations

import time


def wait_until(page, expression: str, *, timeout: float = 10000, poll: float = 0.05):
    """Evaluate ``expression`` every ``poll`` s until it is truthy; TimeoutError after ``timeout`` ms. A page
    navigating meanwhile (an answer's POST and redirect) counts as false, and the next poll asks the new page."""
    deadline = time.monotonic() + timeout / 1000
    while True:
        try:
            if page.evaluate(f"!!({expression})"):
                return
        except Exception as exc:  # playwright's Error, whose module the callers import lazily
            if "Execution context was destroyed" not in str(exc) and "navigat" not in str(exc):
                raise
        if time.monotonic() > deadline:
            raise TimeoutError(f"still false after {timeout:.0f} ms: {expression}")
        time.sleep(poll)
