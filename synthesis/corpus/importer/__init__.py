"""Importing recordings of a real talker: ``python -m synthesis corpus import SRC OUT``.

recordings (finding and decoding media), transcripts, align (PocketSphinx), landmarks (dlib), build (the command).
"""
