"""Features of a corpus: MFCCs from the audio (:mod:`.mfcc`), the Active Appearance Model's parameters
from the video (:mod:`.aam`), and the ``features`` command that writes both for every utterance
(:mod:`.extract`)."""
