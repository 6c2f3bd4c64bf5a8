"""The one command line: ``python -m synthesis ...``.

Each command's arguments are declared here, in one place; its work is done by a ``cmd_*(args) -> int``
function in the module that owns the feature, imported only when that command runs (so ``--help`` and
light commands stay fast and never import torch).
"""
from __future__ import annotations

import argparse
import importlib
import sys


def _handler(target: str):
    def run(args: argparse.Namespace) -> int:
        module, func = target.split(":")
        return getattr(importlib.import_module(module), func)(args)

    return run


def _cmd(sub, name: str, target: str, help: str, description: str | None = None) -> argparse.ArgumentParser:
    p = sub.add_parser(name, help=help, description=description or help,
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.set_defaults(func=_handler(target))
    return p


def _outside_arguments(p: argparse.ArgumentParser, *, videos: bool = False, clips: bool = False) -> None:
    """Other systems' output as conditions, one file per test utterance named by its id (docs/own-system.md)."""
    p.add_argument("--params", action="append", default=[], metavar="NAME=DIR",
                   help="AAM parameters at video rate in the corpus AAM's space: .npy, or predict --format csv/json")
    p.add_argument("--landmarks", action="append", default=[], metavar="NAME=DIR",
                   help="the 34 lower-face points a frame in the recording's pixels: .npy (frames, 34, 2), or "
                        "predict --format csv/json (its landmarks at the canvas's mean pose)")
    if videos:
        p.add_argument("--videos", action="append", default=[], metavar="NAME=DIR",
                       help="any video with its sound (another system's rendered face): its landmarks are tracked")
    if clips:
        p.add_argument("--clips", action="append", default=[], metavar="NAME=DIR",
                       help="finished videos with their sound, taken as they are (re-encoded only where needed)")
    p.add_argument("--scale-videos", action="store_true",
                   help="scale videos of another frame size to the corpus's (refused otherwise)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="synthesis",
        description="Audio-to-visual speech conversion (SW-DNN, Taylor et al. 2016), its HMMI baseline, the "
        "demo talker and the study bundles of the perceptual evaluation.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    # ---- corpus ------------------------------------------------------------------------------------
    corpus = sub.add_parser("corpus", help="build the demo talker's corpus, import recordings, or check a corpus folder")
    csub = corpus.add_subparsers(dest="corpus_command", required=True, metavar="ACTION")
    p = _cmd(csub, "build", "synthesis.corpus.demo_talker.build:cmd_build",
             "synthesise a talking-face corpus with the demo talker (VocalTractLab + a rendered lower face)")
    p.add_argument("out", metavar="OUT", help="corpus folder to write (created; resumed if it holds a build of the same parameters)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--sentences", type=int, default=None, metavar="N",
                     help="the first N Harvard sentences, in list order (default: all 720)")
    src.add_argument("--text-file", default=None, metavar="FILE", help="your own sentences, one per line")
    p.add_argument("--seed", type=int, default=0, help="seed of prosody, pauses, noise floor and split")
    p.add_argument("--workers", type=int, default=None, metavar="W", help="parallel processes (default: CPU count)")
    p.add_argument("--force", action="store_true", help="rebuild an OUT that holds a corpus built with other parameters")

    p = _cmd(csub, "import", "synthesis.corpus.importer.build:cmd_import",
             "import recordings of one talker (video + transcript): phones force-aligned, face landmarks tracked",
             "Import a folder of recordings of one talker into a corpus: each video (anything PyAV reads) with its "
             "sound or a sound file of the same stem, and a transcript of the same stem (.txt, GRID .align, Praat "
             ".TextGrid, HTK .lab; a GRID file name is its own transcript). Phones and words are force-aligned with "
             "PocketSphinx, the 34 lower-face landmarks tracked with dlib. Bad recordings are reported as FILE: reason "
             "and skipped. See docs/real-talkers.md.")
    p.add_argument("src", metavar="SRC", help="folder of recordings, searched recursively")
    p.add_argument("out", metavar="OUT", help="corpus folder to write (created; resumed if it holds an import of SRC)")
    p.add_argument("--workers", type=int, default=None, metavar="W", help="parallel processes (default: CPU count)")
    p.add_argument("--shard", default=None, metavar="K/N",
                   help="import only the K-th of N parts of the sorted stems and write no corpus.json (job arrays)")
    p.add_argument("--keep-word-times", action="store_true",
                   help="keep the word boundaries of a given word alignment and align phones inside them")
    p.add_argument("--lexicon", default=None, metavar="FILE",
                   help="pronunciations of words missing from the CMU dictionary (CMU format: WORD PH1 PH2 ...)")

    p = _cmd(csub, "import-report", "synthesis.corpus.importer.report:cmd_report",
             "an imported corpus: recordings refused by reason, alignment against reference word boundaries, "
             "inner-lip opening of bilabials against open vowels, landmark jitter")
    p.add_argument("corpus", metavar="DIR")
    p.add_argument("--reference", default=None, metavar="SRC",
                   help="folder of reference word alignments by stem (.align, .TextGrid, .lab), e.g. GRID's own")
    p.add_argument("--figures", default=None, metavar="OUT",
                   help="also write mouth crops of bilabial closures and open vowels as PNG into OUT")

    p = _cmd(csub, "check", "synthesis.corpus.check:cmd_check",
             "list every problem of a corpus folder (file and reason); exit non-zero if there is one")
    p.add_argument("corpus", metavar="DIR")
    p = _cmd(csub, "stats", "synthesis.corpus.stats:cmd_stats",
             "hours of audio, size on disk, pauses, and the lip opening and width per phone class")
    p.add_argument("corpus", metavar="DIR")
    p.add_argument("--figures", default=None, metavar="OUT", help="also write frames and a spectrogram as PNG into OUT")
    p.add_argument("--utt", default=None, help="the utterance of the figures (default: the first)")

    # ---- features and rendering ----------------------------------------------------------------------
    p = _cmd(sub, "features", "synthesis.features.extract:cmd_features",
             "write mfcc.npy and visual.npy per utterance and the AAM (aam.npz) at the corpus root")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--workers", type=int, default=None, metavar="W")
    p.add_argument("--force", action="store_true", help="rebuild the AAM and every feature file")
    p.add_argument("--report", action="store_true",
                   help="only print the AAM's dimensions and its reconstruction PSNR on the test frames")

    p = _cmd(sub, "render", "synthesis.render:cmd_render",
             "render AAM parameters (frames x dims, video rate) to an H.264 + AAC MP4 with the given audio")
    p.add_argument("corpus", metavar="CORPUS", help="the corpus whose aam.npz renders the parameters")
    p.add_argument("params", metavar="PARAMS.npy")
    p.add_argument("--audio", required=True, metavar="AUDIO.wav")
    p.add_argument("--out", required=True, metavar="CLIP.mp4")
    p.add_argument("--over", metavar="UTT", default=None,
                   help="draw over this utterance's recorded frames, each at its head pose (default: the AAM's "
                        "canvas frame, one real training frame)")

    # ---- models --------------------------------------------------------------------------------------
    train = sub.add_parser("train", help="train a model on a corpus with features")
    tsub = train.add_subparsers(dest="kind", required=True, metavar="KIND")
    p = _cmd(tsub, "swdnn", "synthesis.models.swdnn:cmd_train",
             "train the sliding-window DNN",
             "Train the sliding-window DNN of Taylor et al. (2016). The paper gives no momentum or batch size: "
             "the defaults here (Nesterov momentum 0.9, batch 128) are ours.")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--out", required=True, metavar="MODEL.pt")
    p.add_argument("--audio-window", type=int, default=32, help="MFCC frames per input window (32 = 340 ms)")
    p.add_argument("--visual-window", type=int, default=3, help="video frames per output window, odd (3 = 100 ms at 30 fps)")
    p.add_argument("--lookahead-ms", type=float, default=None, metavar="MS",
                   help="each video frame needs at most MS of sound after its own time: the audio window slides into "
                        "the past by as much as it takes (default: centred, the paper's 198 ms at 32/3 frames and 30 fps)")
    p.add_argument("--mfcc", type=int, default=25, help="MFCCs kept per frame (13 to 40)")
    p.add_argument("--hidden", type=int, default=2000, help="units per hidden layer")
    p.add_argument("--layers", type=int, default=3, help="hidden layers")
    p.add_argument("--dropout", type=float, default=0.5, help="dropout on the hidden layers")
    p.add_argument("--weight-decay", type=float, default=0.0, metavar="L2",
                   help="L2 penalty on the weights (SGD's weight decay; not in the paper, 0 by default)")
    p.add_argument("--any-voice", action="store_true",
                   help="a face that follows any voice: the inputs are phone posteriors from PocketSphinx's English "
                        "acoustic model of many speakers and the loudness, not the talker's own MFCCs (--mfcc then "
                        "does not apply), trained half on the phones the alignment says were spoken (docs/swdnn.md); "
                        "the look-ahead stays the paper's at the same windows unless --lookahead-ms says otherwise; "
                        "a second network on the posteriors' logarithms, taken when the voice is the training "
                        "talker's, keeps that voice nearly as faithful as the paper's model")
    p.add_argument("--no-own-voice", action="store_true",
                   help="with --any-voice: train only the network for any voice (half the training; the training "
                        "talker's own voice then moves the face less faithfully)")
    p.add_argument("--rest-frames", action="store_true",
                   help="train on every frame, the silences too, not only the speech frames (the paper's), so that "
                        "the network itself rests outside speech; validation stays over the speech frames")
    p.add_argument("--lr", type=float, default=1e-4, help="learning rate (SGD)")
    p.add_argument("--momentum", type=float, default=0.9, help="Nesterov momentum (not given in the paper)")
    p.add_argument("--batch-size", type=int, default=128, help="mini-batch size (not given in the paper)")
    p.add_argument("--epochs", type=int, default=200, help="epochs; the best epoch on validation is kept")
    p.add_argument("--patience", type=int, default=None, help="stop early after this many epochs without improvement")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default=None, help="torch device (default: cuda where present, else cpu)")

    p = _cmd(tsub, "hmmi", "synthesis.models.hmmi.commands:cmd_train",
             "train the HMM-inversion baseline (joint audio-visual phone HMMs, Choi et al.)")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--out", required=True, metavar="MODEL")
    p.add_argument("--mfcc", type=int, default=25, help="MFCCs kept per frame (as the SW-DNN)")
    p.add_argument("--deltas", action="store_true", help="append delta MFCCs (off by default, as in the paper's setup)")
    p.add_argument("--states", type=int, default=3, help="emitting states per phone model")
    p.add_argument("--mixtures", type=int, default=3, help="Gaussian mixtures per state")
    p.add_argument("--iterations", type=int, default=10, help="Baum-Welch re-estimation iterations")
    p.add_argument("--seed", type=int, default=0)

    p = _cmd(sub, "predict", "synthesis.trajectories:cmd_predict",
             "predict AAM parameters at video rate from audio, with any kind of model file")
    p.add_argument("model", metavar="MODEL")
    p.add_argument("audio", metavar="AUDIO", nargs="+", help="audio file(s): any rate, mono or stereo")
    p.add_argument("--out", required=True, metavar="PARAMS.npy",
                   help="output file (one audio file) or folder (several: one AUDIO-STEM.npy each)")
    p.add_argument("--oracle-labels", default=None, metavar="PHONES.lab",
                   help="HMMI only: invert with the true phone sequence and boundaries instead of decoding")
    p.add_argument("--format", default="npy", choices=["npy", "csv", "json"],
                   help="npy: the parameters alone (what render reads); csv and json: per frame the time, the "
                        "parameters and, with --corpus, the landmarks (docs/live.md)")
    p.add_argument("--corpus", default=None, metavar="CORPUS",
                   help="the corpus whose aam.npz gives the landmark positions and names (csv, json)")

    p = _cmd(sub, "live", "synthesis.live.server:cmd_live",
             "serve the live page: speak into a browser and watch the face follow (docs/live.md)")
    p.add_argument("corpus", metavar="CORPUS", help="the corpus whose aam.npz draws the face")
    p.add_argument("model", metavar="MODEL", help="a SW-DNN model file trained for that AAM: the page's default")
    p.add_argument("--model", dest="other_model", action="append", metavar="NAME=MODEL",
                   help="another SW-DNN (another look-ahead, say) the page offers as a choice (repeat)")
    p.add_argument("--bind", default="127.0.0.1:8766", metavar="HOST:PORT",
                   help="address to listen on; loopback by default (a public demo goes behind a TLS proxy)")
    p.add_argument("--max-sessions", type=int, default=32, help="live sessions at once; the next is refused")
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads of the network (one: at live batch sizes a second thread's synchronisation "
                        "costs more than it gives on a busy machine)")

    # ---- experiments and benchmarks ------------------------------------------------------------------
    exp = sub.add_parser("experiment", help="the paper's window grid, MFCC sweep and randomised search")
    esub = exp.add_subparsers(dest="experiment", required=True, metavar="EXPERIMENT")
    for name, help_ in [("windows", "Table 1: validation MSE over audio x visual windows"),
                        ("mfcc", "Figure 1: validation MSE against the number of MFCCs"),
                        ("search", "the paper's randomised hyper-parameter search")]:
        p = _cmd(esub, name, f"synthesis.objective.experiments:cmd_{name}", help_)
        p.add_argument("corpus", metavar="CORPUS")
        p.add_argument("--out", default=None, metavar="DIR", help="results folder (default: CORPUS/experiments/" + name + ")")
        p.add_argument("--epochs", type=int, default=20, help="epochs per cell (the paper's selection budget)")
        if name != "search":
            p.add_argument("--lr", type=float, default=1e-4, help="learning rate of every cell (the paper's 1e-4)")
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--workers", type=int, default=1,
                       help="cells trained at once, each in its own process at one torch thread (on a CPU, one a "
                            "core: two one-thread trainings finish sooner than one at two threads)")
        if name == "search":
            p.add_argument("--trials", type=int, default=20)

    p = _cmd(esub, "lookahead", "synthesis.objective.lookahead:cmd_lookahead",
             "what a shorter look-ahead costs: one SW-DNN per look-ahead, scored on the test split as Table 2")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--lookahead-ms", default="0,40,80,120,160,198", metavar="MS,MS",
                   help="look-aheads to train (below what any frame needs: trained at that floor)")
    p.add_argument("--epochs", type=int, default=5, help="epochs per model (Table 1's budget)")
    p.add_argument("--lr", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model", action="append", metavar="NAME=MODEL",
                   help="a reference scored the same way (the frame-wise DNN, the HMMI; repeat)")
    p.add_argument("--out", default=None, metavar="DIR", help="results folder (default: CORPUS/experiments/lookahead)")
    p = _cmd(esub, "voices", "synthesis.objective.voices:cmd_voices",
             "does the face follow whoever speaks: each model driven by each voice corpus's sound, its lip opening "
             "against that talker's own (voices.csv, voices.png)")
    p.add_argument("corpus", metavar="CORPUS", help="the corpus whose face the models were trained on")
    p.add_argument("--model", action="append", metavar="NAME=MODEL", help="a model of CORPUS's face (repeat)")
    p.add_argument("--voice", action="append", metavar="VOICE_CORPUS",
                   help="a corpus whose sound drives the models and whose lips they are held to (repeat; CORPUS's "
                        "own voice, its test split, is always included)")
    p.add_argument("--out", default=None, metavar="DIR", help="results folder (default: CORPUS/experiments/voices)")
    p = _cmd(esub, "agreement", "synthesis.objective.agreement:cmd_agreement",
             "how faithfully the demo talker's own articulation follows another talker's lips: it says each "
             "voice sentence with that sentence's aligned phones and timing (agreement.csv)")
    p.add_argument("--voice", action="append", metavar="VOICE_CORPUS",
                   help="a corpus whose aligned phones the demo talker says and whose lips it is held to (repeat)")
    p.add_argument("--workers", type=int, default=2, help="sentences synthesised at once (about 10 CPU s each)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="results folder (default: the first VOICE_CORPUS/experiments/agreement); a rerun resumes")
    p = _cmd(esub, "faces", "synthesis.objective.faces:cmd_faces",
             "outside the mouth: cheek colour against GT, its flicker and lip sharpness of every condition's clips")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--model", action="append", metavar="NAME=MODEL", help="a model's condition (repeat)")
    p.add_argument("--sentences", type=int, default=20, metavar="N", help="test sentences drawn with --seed, as bundle draws them")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, metavar="DIR", help="results folder (default: CORPUS/experiments/faces)")

    bench = sub.add_parser("bench", help="speed benchmarks, as multiples of real time and of a matrix product")
    bsub = bench.add_subparsers(dest="bench", required=True, metavar="WHAT")
    p = _cmd(bsub, "features", "synthesis.bench.features:cmd_bench", "MFCC, AAM encode, render-and-encode speed")
    p.add_argument("corpus", metavar="CORPUS", nargs="?", default=None,
                   help="a corpus with features (default: a small one built in a temporary folder)")
    p.add_argument("--threads", type=int, default=None,
                   help="threads of the MFCC front end and the matrix product (default: OMP_NUM_THREADS, else every CPU)")
    p = _cmd(bsub, "render", "synthesis.bench.render:cmd_bench",
             "render speed: the `render` command as a whole process, and clips over recorded frames")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--frames", type=int, default=4000, metavar="N", help="frames of the `render` run (default 4000)")
    p = _cmd(bsub, "swdnn", "synthesis.bench.swdnn:cmd_bench", "SW-DNN prediction (batched, streaming) and training speed")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's, from OMP_NUM_THREADS)")
    p = _cmd(bsub, "live", "synthesis.bench.live:cmd_bench",
             "the live server: one session's latency, and how many simultaneous sessions stay real-time")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("model", metavar="MODEL")
    p.add_argument("--sessions", default="1,10,20,25,30,40", help="session counts to try, comma-separated")
    p.add_argument("--seconds", type=float, default=10.0, help="seconds of speech each session streams per step")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the server's network")
    p.add_argument("--stop-early", action="store_true", help="stop at the first count that is not real-time")
    p = _cmd(bsub, "hmmi", "synthesis.bench.hmmi:cmd_bench",
             "HMMI on a split, transcript-free and with oracle labels: MSE, correlation, iterations, speed, Figure 3")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("model", metavar="MODEL")
    p.add_argument("--out", required=True, metavar="DIR", help="hmmi_benchmark.json and figure3.png go here")
    p.add_argument("--split", default="test", choices=["train", "val", "test"])
    p.add_argument("--figure-sentence", default=None, metavar="UTT", help="the sentence of Figure 3 (default: the split's first)")

    # ---- the sync judge (synthesis/judge) ------------------------------------------------------------
    judge = sub.add_parser("judge", help="a lip-sync judge trained on the talker: offsets and LSE scores for any clip")
    jsub = judge.add_subparsers(dest="judge_command", required=True, metavar="ACTION")
    p = _cmd(jsub, "train", "synthesis.judge:cmd_train",
             "train a SyncNet-style lip-sync judge on a corpus's own recordings (train split, validated on val)")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--out", required=True, metavar="JUDGE.pt")
    p.add_argument("--epochs", type=int, default=40, help="at most this many passes over the training windows")
    p.add_argument("--batch-clips", type=int, default=16, metavar="N",
                   help="clips per batch: each window is contrasted with every window of all of them")
    p.add_argument("--lr", type=float, default=2e-3, help="AdamW learning rate (cosine schedule)")
    p.add_argument("--hidden", type=int, default=256, metavar="N", help="units per hidden layer of each encoder")
    p.add_argument("--embedding", type=int, default=64, metavar="N", help="embedding dimensions")
    p.add_argument("--landmarks", default="auto", choices=["auto", "corpus", "tracked", "both"],
                   help="the lips trained on: each utterance's landmarks.npy, the importer's tracker on its "
                        "video.mp4, or both (each epoch one, drawn per clip); auto: corpus where corpus.json says "
                        "its landmarks are the tracker's (imported recordings), else both (docs/judge.md)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, metavar="W", help="processes reading the clips")
    p.add_argument("--threads", type=int, default=1, metavar="T",
                   help="torch threads (one is as fast for these small layers, and never spins on a busy machine)")
    p = _cmd(jsub, "offset", "synthesis.judge:cmd_offset",
             "each video's audio-visual offset (ms, positive: the sound is late), confidence (LSE-C) and distance (LSE-D)")
    p.add_argument("judge", metavar="JUDGE.pt")
    p.add_argument("videos", nargs="+", metavar="VIDEO")
    p.add_argument("--json", action="store_true", help="one JSON object a line")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="processes scoring clips (one thread each)")
    p.add_argument("--threads", type=int, default=1, metavar="T", help="torch threads with one worker")
    # ---- end of the sync judge ------------------------------------------------------------------------

    # ---- evaluation and the study ------------------------------------------------------------------------
    p = _cmd(sub, "evaluate", "synthesis.objective.evaluate:cmd_evaluate",
             "the paper's objective evaluation on the test split: Table 2, Figures 3 to 5, report.md")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--model", action="append", default=[], metavar="NAME=MODEL",
                   help="a model file (repeatable); none at all is allowed when outside conditions are given")
    p.add_argument("--framewise", default=None, metavar="MODEL", help="a frame-wise DNN (visual window 1) as a baseline")
    _outside_arguments(p, videos=True)
    p.add_argument("--workers", type=int, default=None, metavar="W", help="processes tracking --videos (default 1)")
    p.add_argument("--judge", default=None, metavar="JUDGE.pt",
                   help="a sync judge (synthesis judge train): adds sync_offset_ms, lse_c, lse_d, and rows for the "
                        "recording and GT, to Table 2")
    p.add_argument("--out", required=True, metavar="DIR")

    p = _cmd(sub, "bundle", "synthesis.bundle:cmd_bundle",
             "render a study bundle (GT and one clip per model for N test sentences) for the platform")
    p.add_argument("corpus", metavar="CORPUS")
    p.add_argument("--model", action="append", default=[], metavar="NAME=MODEL",
                   help="NAME= may be left out: the model's kind names the condition (SW-DNN, HMMI)")
    _outside_arguments(p, clips=True)
    p.add_argument("--sentences", type=int, default=20, metavar="N")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, metavar="W")
    p.add_argument("--out", required=True, metavar="SET.zip")
    p.add_argument("--force", action="store_true", help="replace an existing SET.zip and SET.sync.csv")
    p.add_argument("--catch", type=int, default=0, metavar="N",
                   help="add N catch trials (bundle format 2): clips whose answer is known, for excluding inattention")
    p.add_argument("--catch-kinds", default="shifted,frozen", metavar="K,K",
                   help="which catch clips, in turn: shifted, frozen, recording (the raw recording, answer Real: "
                        "opt-in, since its sharper mouth teaches participants what every render lacks; docs/study.md)")
    p.add_argument("--allow-offsets", action="store_true",
                   help="write the bundle even if a clip's sound is beyond the ITU-R BT.1359 sync thresholds")
    p.add_argument("--judge", default=None, metavar="JUDGE.pt",
                   help="time every clip with this sync judge (synthesis judge train); its verdict decides")
    p.add_argument("--paradigm", default="real-or-synthesised",
                   choices=["real-or-synthesised", "ab", "acr", "acr-hr", "mushra"],
                   help="the study's test (bundle format 3 for any but the paper's): A/B preference, ACR / ACR-HR "
                        "ratings, or MUSHRA, which adds a low anchor condition (the frozen face); docs/study.md")

    p = _cmd(sub, "demo", "synthesis.demo:cmd_demo",
             "the whole pipeline on the demo talker, then serve the study (what `make demo` runs)")
    p.add_argument("--work", default="work", metavar="DIR")
    p.add_argument("--full", action="store_true", help="all 720 Harvard sentences (default: a 150-sentence subset)")
    p.add_argument("--no-serve", action="store_true", help="stop after importing the study")

    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    except ValueError as exc:
        # Every bad-input error class of the project (CorpusError, MediaError, ParameterError, ...) is a
        # ValueError whose message names the file or value and the reason.
        if type(exc) is ValueError:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
