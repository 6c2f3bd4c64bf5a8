"""Would a per-frame head pose in the reference lift r? The pose: the image positions of the nostrils and the
subnasale (and with them the jaw's two upper ends), centred on each sentence's rest; a linear map from it to
y, fitted on the training sentences' frames at rest (where no speech moves the face); over the test
sentences' speech frames this prints the SW-DNN's r against GT's y and against y less the pose's share,
and the pose share's own r with y. Usage: python tests/grid/pose_reference.py CORPUS EVAL_DIR"""
import sys

sys.path.insert(0, ".")
import numpy as np  # noqa: E402

from synthesis.corpus import Corpus, rest_frames  # noqa: E402
from synthesis.objective.evaluate import sentence_correlation, speech_frames  # noqa: E402

c = Corpus(sys.argv[1])
names = c.meta["landmark_names"]
for label, points in {"nose": ["nostril_left", "subnasale", "nostril_right"],
                      "nose and the jaw's upper ends": ["nostril_left", "subnasale", "nostril_right", "jaw_00", "jaw_10"]}.items():
    idx = [names.index(p) for p in points]

    def sentence(u):
        y, lm = c.visual(u).astype(np.float64), c.landmarks(u)[:, idx].astype(np.float64)
        n = min(len(y), len(lm))
        pose, rest = lm[:n].reshape(n, -1), rest_frames(c.phones(u), n, c.fps)
        return y[:n], pose - pose[rest].mean(0), rest

    X, Y = [], []
    for u in c.ids("train"):
        y, pose, rest = sentence(u)
        if rest.sum() >= 3:
            X.append(pose[rest])
            Y.append(y[rest] - y[rest].mean(0))
    W, *_ = np.linalg.lstsq(np.concatenate(X), np.concatenate(Y), rcond=None)
    r_plain, r_free, r_pose = [], [], []
    for u in c.ids("test"):
        y, pose, _ = sentence(u)
        sp = speech_frames(c.phones(u), len(y), c.fps)
        pred, y_pose = np.load(f"{sys.argv[2]}/predictions/SW-DNN/{u}.npy")[: len(y)], pose @ W
        r_plain.append(sentence_correlation(pred[sp], y[sp]))
        r_free.append(sentence_correlation(pred[sp], (y - y_pose)[sp]))
        r_pose.append(sentence_correlation(y_pose[sp], y[sp]))
    print(f"{label}: SW-DNN r against y {np.nanmean(r_plain):.3f}, against y less the pose's share "
          f"{np.nanmean(r_free):.3f}; the pose's share against y: r = {np.nanmean(r_pose):.3f}")
