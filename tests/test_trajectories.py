"""Trajectories out: `predict --format npy|csv|json --corpus` and the live page's file mode, whose MP4 is
`render` of `predict`'s output frame for frame."""
from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest

from live_helpers import running

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def setup(tiny_features, tiny_swdnn, tmp_path_factory):
    from synthesis.corpus import Corpus

    corpus = Corpus(tiny_features)
    utt = corpus.ids("test")[0]
    return {"corpus": corpus, "model": tiny_swdnn, "audio": corpus.path(utt, "audio.wav"),
            "out": tmp_path_factory.mktemp("trajectories")}


def predict(setup, fmt, *extra):
    from synthesis.cli import main

    out = setup["out"] / f"t.{fmt}"
    assert main(["predict", str(setup["model"]), str(setup["audio"]), "--out", str(out), "--format", fmt,
                 *extra]) == 0
    return out


def expected(setup):
    from synthesis.features.aam import AAM
    from synthesis.media import read_audio
    from synthesis.models import load_model

    model = load_model(setup["model"])
    params = model.predict(*read_audio(setup["audio"]))
    aam = AAM.load(setup["corpus"].aam_path)
    return params, aam.shape(params), model.fps


def test_csv_trajectories_load_in_pandas_with_time_parameters_and_named_landmarks(setup):
    import pandas as pd

    params, landmarks, fps = expected(setup)
    df = pd.read_csv(predict(setup, "csv", "--corpus", str(setup["corpus"].root)))
    names = setup["corpus"].meta["landmark_names"]
    assert len(names) == 34 and len(df) == len(params)
    assert list(df.columns[:2]) == ["frame", "time_s"] and list(df["frame"]) == list(range(len(params)))
    assert np.allclose(df["time_s"], np.arange(len(params)) / fps)
    assert np.allclose(df[[f"p{i:02d}" for i in range(params.shape[1])]].to_numpy(), params, rtol=1e-5, atol=1e-3)
    assert list(df.columns[2 + params.shape[1]:]) == [f"{n}_{a}" for n in names for a in "xy"] + ["aam_hash"]
    from synthesis.features.aam import aam_hash

    assert set(df["aam_hash"]) == {aam_hash(setup["corpus"].aam_path)}  # whose canvas the points are drawn on
    lip = df[["inner_lip_upper_1_x", "inner_lip_upper_1_y"]].to_numpy()
    assert np.allclose(lip, landmarks[:, names.index("inner_lip_upper_1")], atol=1e-3)


def test_json_trajectories_carry_fps_names_and_per_frame_landmarks(setup):
    params, landmarks, fps = expected(setup)
    doc = json.loads(predict(setup, "json", "--corpus", str(setup["corpus"].root)).read_text())
    assert doc["fps"] == fps and doc["frames"] == len(params) == len(doc["params"]) == len(doc["time_s"])
    assert doc["landmark_names"] == setup["corpus"].meta["landmark_names"]
    assert np.array(doc["landmarks"]).shape == (len(params), 34, 2)
    assert np.allclose(doc["landmarks"], landmarks, atol=1e-3)
    assert np.allclose(doc["params"], params, atol=1e-3)
    assert doc["time_s"][1] == pytest.approx(1 / fps)


def test_json_without_the_corpus_has_no_landmarks_and_npy_is_the_parameters_render_reads(setup):
    params, _, _ = expected(setup)
    doc = json.loads(predict(setup, "json").read_text())
    assert doc["landmarks"] is None and doc["landmark_names"] is None and doc["frames"] == len(params)
    assert np.allclose(np.load(predict(setup, "npy")), params)


def test_predict_refuses_a_corpus_of_another_aam(setup, tmp_path, capsys, corpus_with_another_aam):
    from synthesis.cli import main

    other = corpus_with_another_aam(setup["corpus"].root)
    out = tmp_path / "t.csv"
    assert main(["predict", str(setup["model"]), str(setup["audio"]), "--out", str(out), "--format", "csv",
                 "--corpus", str(other)]) == 2
    assert "trained for another AAM" in capsys.readouterr().err and not out.exists()


def test_file_mode_gives_the_mp4_of_render_of_predict_and_the_same_trajectories(setup, tmp_path):
    import aiohttp
    import pandas as pd

    from synthesis.cli import main
    from synthesis.live.server import load_server
    from synthesis.media import probe_mp4, read_video_frames

    server = load_server(setup["corpus"].root, setup["model"])

    async def scenario():
        async with running(server) as base, aiohttp.ClientSession() as http:
            async with http.post(base + "/file?name=speech.wav", data=setup["audio"].read_bytes()) as r:
                assert r.status == 200, await r.text()
                result = await r.json()
            files = {}
            for ext in ("mp4", "csv", "json", "npy"):
                async with http.get(f"{base}/file/{result['id']}.{ext}") as r:
                    assert r.status == 200
                    assert r.headers["Content-Disposition"] == f'attachment; filename="speech.{ext}"'
                    files[ext] = await r.read()
            async with http.post(base + "/file?name=junk.wav", data=b"RIFF nonsense") as r:
                refused = (r.status, await r.text())
            return result, files, refused

    result, files, refused = asyncio.run(scenario())
    params_npy = predict(setup, "npy")
    cli_mp4 = tmp_path / "cli.mp4"
    assert main(["render", str(setup["corpus"].root), str(params_npy), "--audio", str(setup["audio"]),
                 "--out", str(cli_mp4)]) == 0
    page_mp4 = tmp_path / "page.mp4"
    page_mp4.write_bytes(files["mp4"])
    a, b = read_video_frames(cli_mp4), read_video_frames(page_mp4)
    assert len(a) == len(b) == result["frames"] == probe_mp4(page_mp4).frames
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 2  # the same renderer and encoder
    assert np.allclose(result["params"], np.load(params_npy), atol=1e-3)
    (tmp_path / "t.csv").write_bytes(files["csv"])
    assert len(pd.read_csv(tmp_path / "t.csv")) == result["frames"]
    doc = json.loads(files["json"])
    assert doc["frames"] == result["frames"] and len(doc["landmark_names"]) == 34
    assert refused[0] == 400 and "junk.wav" in refused[1]
