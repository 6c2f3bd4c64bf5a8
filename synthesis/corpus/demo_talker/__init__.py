"""The demo talker: English sentences pronounced through the CMU dictionary (:mod:`.phonetics`), spoken by
the VocalTractLab articulatory synthesiser, whose lip, jaw and tongue trajectories drive a rendered lower
face (:mod:`.face`); :mod:`.build` writes the corpus (``synthesis corpus build``)."""
