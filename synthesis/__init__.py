"""The pipeline around the SW-DNN: corpus and demo talker, features, AAM, HMMI, rendering, evaluation,
study bundles, and the command line ``python -m synthesis``."""
