"""Contact sheet of one test sentence: recorded | GT | SW-DNN | HMMI, every clip drawn over the sentence's own frames.
Usage: python tests/grid/contact.py CORPUS WORK [UTT]; writes WORK/contact/*.mp4 and WORK/contact/contact.png."""
import sys
from pathlib import Path
sys.path.insert(0, ".")
from synthesis.features.aam import AAM
from synthesis.corpus import Corpus
from synthesis.models import load_model
from synthesis.render import contact_sheet, recorded_frames, render_clip

corpus, work = Corpus(sys.argv[1]), Path(sys.argv[2])
utt = sys.argv[3] if len(sys.argv) > 3 else corpus.ids("test")[0]
out = work / "contact"; out.mkdir(parents=True, exist_ok=True)
aam = AAM.load(corpus.aam_path)
audio, rate = corpus.audio(utt)
frames, landmarks, reference = recorded_frames(corpus, utt)
params = {"GT": corpus.visual(utt), "SW-DNN": load_model(work / "models/swdnn.pt").predict(audio, rate),
          "HMMI": load_model(work / "models/hmmi.pt").predict(audio, rate)}
clips = {"recorded": corpus.path(utt, "video.mp4")}
for name, p in params.items():
    clips[f"rendered {name}"] = out / f"{utt}-{name}.mp4"
    render_clip(aam, p, audio, rate, clips[f"rendered {name}"], fps=corpus.fps, frames=frames, landmarks=landmarks,
                reference=reference)
lm = landmarks.reshape(-1, 2)
(x0, y0), (x1, y1) = lm.min(0), lm.max(0)
h, w = frames.shape[1:3]
box = (int(max(x0 - 25, 0)), int(max(y0 - 0.9 * (y1 - y0), 0)), int(min(x1 + 25, w)), int(min(y1 + 15, h)))
contact_sheet(clips, out / "contact.png", n=8, box=box,
              title=f"{corpus.name} {utt}: \"{corpus.text(utt)}\" (recorded, then every condition over its frames)")
print(out / "contact.png", utt, box)
