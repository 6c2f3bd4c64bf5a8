"""``python -m synthesis bench hmmi CORPUS MODEL --out DIR``: the HMMI on a split, transcript-free and with
oracle labels, against the training mean; the evaluation's own measures."""
from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus
from synthesis.media import mono
from synthesis.models.hmmi.config import KIND, HMMIError
from synthesis.models.hmmi.decoding import phone_scores
from synthesis.models.hmmi.features import frame_ranges
from synthesis.models.hmmi.model import HMMIModel
from synthesis.objective.evaluate import Sentence, figure3, mean_se, sentence_correlation, sentence_mse, speech_frames, training_mean


def benchmark(corpus: Corpus, model: HMMIModel, out: Path, *, split: str = "test", figure_utt: str | None = None,
              progress: bool = True) -> dict:
    """HMMI on a split, transcript-free and oracle, against always predicting the training mean.

    Over each sentence's speech frames (``evaluate.speech_frames``), in raw AAM units: MSE and correlation
    per sentence (``evaluate.sentence_mse`` / ``sentence_correlation``), averaged over sentences; inversion
    iterations and seconds per second of audio; the decoding's phone correct and accuracy. Writes
    ``OUT/hmmi_benchmark.json`` and ``OUT/figure3.png`` (the first AAM parameter of ``figure_utt``, default
    the first sentence of the split: ground truth, HMMI and HMMI with oracle labels, phones on the axis).
    """
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    mean = training_mean(corpus)
    rows, sentences = [], {}
    for utt in tqdm(corpus.ids(split), desc=f"HMMI on {split}", unit="sentence", disable=not progress):
        audio, rate = corpus.audio(utt)
        gt = corpus.visual(utt).astype(np.float64)
        phones = corpus.phones(utt)
        speech = speech_frames(phones, len(gt), corpus.fps)
        row = {"utt": utt, "seconds_audio": len(mono(audio)) / rate}
        preds = {}
        for mode, labels in (("decoded", None), ("oracle", phones)):
            pred = model.predict(audio, rate, phones=labels).astype(np.float64)
            info = model.last_inversion_
            preds[mode] = pred
            row[mode] = {"mse": sentence_mse(pred[speech], gt[speech]),
                         "cc": sentence_correlation(pred[speech], gt[speech]),
                         "iterations": info["iterations"], "seconds": info["seconds"]}
            if labels is None:
                ref = [model.phone_unit_.get(lab, lab) for lab, _, _ in frame_ranges(phones, info["frames"])]
                row[mode]["phone_correct"], row[mode]["phone_accuracy"] = phone_scores(
                    ref, [u for u, _, _ in info["phones"]])
        row["mean"] = {"mse": sentence_mse(np.broadcast_to(mean, gt[speech].shape), gt[speech])}
        rows.append(row)
        sentences[utt] = Sentence(utt, phones, gt, speech, {"HMMI": preds["decoded"], "HMMI, oracle labels": preds["oracle"]})
    seconds = sum(r["seconds_audio"] for r in rows)
    summary = {"corpus": str(corpus.root), "split": split, "sentences": len(rows), "audio_seconds": seconds,
               "config": asdict(model.config)}
    for mode in ("decoded", "oracle"):
        summary[mode] = {k: mean_se([r[mode][k] for r in rows]) for k in rows[0][mode]}
        summary[mode]["seconds_per_audio_second"] = sum(r[mode]["seconds"] for r in rows) / seconds
    summary["mean"] = {"mse": mean_se([r["mean"]["mse"] for r in rows])}
    s = sentences[figure_utt or rows[0]["utt"]]
    figure3(s, ["HMMI", "HMMI, oracle labels"], corpus.fps, out)
    (out / "hmmi_benchmark.json").write_text(json.dumps({"summary": summary, "sentences": rows}, indent=1))
    return summary


def cmd_bench(args) -> int:
    """``python -m synthesis bench hmmi CORPUS MODEL --out DIR``."""
    from synthesis.models import load_model

    model = load_model(args.model)
    if model.kind != KIND:
        raise HMMIError(f"{args.model} is a {model.kind!r} model; bench hmmi needs an HMMI model")
    s = benchmark(Corpus(args.corpus), model, Path(args.out), split=args.split, figure_utt=args.figure_sentence)
    print(f"HMMI on {s['sentences']} {s['split']} sentences ({s['audio_seconds']:.0f} s of audio), speech frames, "
          f"raw AAM units (mean +- s.e. over sentences):")
    for mode, name in (("decoded", "transcript-free"), ("oracle", "oracle labels")):
        r = s[mode]
        print(f"  {name:16s} MSE {r['mse'][0]:.2f} +- {r['mse'][1]:.2f}  CC {r['cc'][0]:.3f} +- {r['cc'][1]:.3f}  "
              f"iterations {r['iterations'][0]:.1f}  {r['seconds_per_audio_second']:.3f} s per s of audio"
              + (f"  phones correct {r['phone_correct'][0]:.2f} accuracy {r['phone_accuracy'][0]:.2f}"
                 if "phone_correct" in r else ""))
    print(f"  training mean    MSE {s['mean']['mse'][0]:.2f} +- {s['mean']['mse'][1]:.2f}")
    print(f"{args.out}/hmmi_benchmark.json, {args.out}/figure3.png")
    return 0
