"""Close-up of the cheeks: one sentence recorded, then GT, SW-DNN and HMMI drawn over its frames, before and
after (two runs: CORPUS WORK pairs), the cheek discs of `experiment faces` outlined on the recording.
Usage: python tests/grid/cheeks.py UTT OUT.png LABEL=CORPUS:WORK [LABEL=CORPUS:WORK]"""
import sys
sys.path.insert(0, ".")
import cv2
import numpy as np
from synthesis.corpus import Corpus
from synthesis.features.aam import AAM
from synthesis.models import load_model
from synthesis.objective.faces import cheek_discs
from synthesis.render import recorded_frames

utt, out, runs = sys.argv[1], sys.argv[2], [a.split("=", 1) for a in sys.argv[3:]]
SCALE, PICKS = 2, 4
blocks = []
for label, spec in runs:
    root, work = spec.split(":")
    c = Corpus(root)
    aam = AAM.load(c.aam_path)
    video, lms, ref = recorded_frames(c, utt)
    audio, rate = c.audio(utt)
    n = len(video)
    params = {"GT": c.visual(utt)[:n], "SW-DNN": load_model(f"{work}/models/swdnn.pt").predict(audio, rate)[:n],
              "HMMI": load_model(f"{work}/models/hmmi.pt").predict(audio, rate)[:n]}
    ks = np.linspace(n * 0.2, n * 0.75, PICKS).round().astype(int)
    names = c.meta["landmark_names"]
    discs = cheek_discs(lms, names)
    lm = lms.reshape(-1, 2)
    (x0, y0), (x1, y1) = lm.min(0), lm.max(0)
    box = int(max(x0 - 15, 0)), int(max(y0 - 0.45 * (y1 - y0), 0)), int(x1 + 15), int(y1 + 5)
    rows = {"recorded": []}
    for k in ks:
        f = np.ascontiguousarray(video[k])
        for x, y, r in discs[k]:
            cv2.circle(f, (int(round(x)), int(round(y))), int(round(r)), (255, 255, 255), 1, cv2.LINE_AA)
        rows["recorded"].append(f)
    for name, p in params.items():
        frames = list(aam.render_many(np.asarray(p, np.float32), frames=video, landmarks=lms, reference=ref))
        rows[name] = [frames[k] for k in ks]
    for name, imgs in rows.items():
        strip = np.concatenate([cv2.resize(i[box[1]:box[3], box[0]:box[2]], None, fx=SCALE, fy=SCALE,
                                           interpolation=cv2.INTER_NEAREST) for i in imgs], axis=1)
        bar = np.full((22, strip.shape[1], 3), 255, np.uint8)
        cv2.putText(bar, f"{label}: {name}", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
        blocks += [bar, strip]
width = max(b.shape[1] for b in blocks)
sheet = np.concatenate([np.pad(b, ((0, 0), (0, width - b.shape[1]), (0, 0)), constant_values=255) for b in blocks])
cv2.imwrite(out, cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
print(out, sheet.shape, "frames", ks.tolist())
