"""``corpus import --shard K/N``: N jobs share an import, and a last run without --shard finishes it."""
import json
import shutil
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

GRID = Path(__file__).parent / "fixtures" / "grid"


def test_shards_write_only_utterances_and_a_plain_run_resumes_and_finishes(tmp_path):
    from synthesis.corpus import Corpus
    from synthesis.corpus.importer.build import import_corpus

    src = tmp_path / "src"
    src.mkdir()
    for stem in ("bbaf2n", "pbac2p", "sbaa4n"):
        shutil.copy(GRID / f"{stem}.mkv", src)
        shutil.copy(GRID / f"{stem}.align", src)
    out = tmp_path / "corpus"

    first = import_corpus(src, out, shard=(1, 2), workers=1, progress=False)
    assert (first["imported"], first["corpus"]) == (2, None)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["bbaf2n", "pbac2p"]
    second = import_corpus(src, out, shard=(2, 2), workers=1, progress=False)
    assert second["imported"] == 1 and not (out / "corpus.json").exists()

    last = import_corpus(src, out, workers=1, progress=False)
    assert (last["imported"], last["already"]) == (0, 3)
    corpus = Corpus(out)
    assert sorted(corpus.ids()) == ["bbaf2n", "pbac2p", "sbaa4n"]
    assert corpus.meta["build"]["source"] == str(src.resolve())
    assert json.loads((out / "import_report.json").read_text())["refused"] == []


def test_a_bad_shard_and_other_options_on_the_same_out_are_refused(tmp_path):
    from synthesis.corpus.importer.build import ImportError_, import_corpus, parse_shard

    assert parse_shard("3/10") == (3, 10)
    for bad in ("0/3", "4/3", "1-3", "a/b"):
        with pytest.raises(ImportError_, match="--shard"):
            parse_shard(bad)
    out = tmp_path / "corpus"
    out.mkdir()
    (out / ".import.json").write_text(json.dumps({"talker": "imported recordings", "source": "/elsewhere"}))
    with pytest.raises(ImportError_, match=r"holds an import with other parameters \(.*source"):
        import_corpus(GRID, out, workers=1, progress=False)
