"""Would a per-frame light in the reference lift r? Each frame's gain and offset per colour, fitted over the
shape-free skin away from the lips (pixels further than SKIN mouth widths from every lip point of the mean
shape) against the sentence's reference texture, are taken out of its texture before it is encoded; over
the first 40 test sentences' speech frames this prints the SW-DNN's r against GT's y and against the
light-normalised y, the light's share of y's within-sentence variance, and how the gain follows mode 1 (the
mouth opening: what a fair reference must not carry). Usage: python tests/grid/light_reference.py CORPUS
EVAL_DIR [SKIN=0.3]"""
import sys

sys.path.insert(0, ".")
import numpy as np  # noqa: E402

from synthesis.corpus import Corpus  # noqa: E402
from synthesis.features.aam import AAM, Reference  # noqa: E402
from synthesis.media import read_video_frames  # noqa: E402
from synthesis.objective.evaluate import sentence_correlation, speech_frames  # noqa: E402

c = Corpus(sys.argv[1])
aam = AAM.load(c.aam_path)
lips = aam.mean_shape_[:20]  # outer and inner lip points come first in the corpus's landmark_names
mouth_width = np.linalg.norm(lips[0] - lips[6])
distance = np.min(np.linalg.norm(aam.pixels_[:, None].astype(np.float64) - lips[None], axis=2), axis=1)
skin = distance > float(sys.argv[3] if len(sys.argv) > 3 else 0.3) * mouth_width
print(f"{skin.sum()} skin pixels of {len(skin)}")


r_plain, r_normalised, follows_mouth, share = [], [], [], []
for u in c.ids("test")[:40]:
    landmarks, video = c.landmarks(u).astype(np.float64), read_video_frames(c.path(u, "video.mp4"))
    m = min(len(video), len(landmarks))
    reference = Reference.load(c.path(u, "reference.npz"))
    d_shape, textures = aam._shape_free(video[:m], landmarks[:m])
    rgb, ref_rgb = textures.reshape(m, -1, 3), reference.texture.reshape(-1, 3)
    normalised, gains = np.empty_like(rgb), []
    for ch in range(3):
        design = np.stack([ref_rgb[skin, ch], np.ones(skin.sum())], 1)
        (gain, offset), *_ = np.linalg.lstsq(design, rgb[:, skin, ch].T, rcond=None)
        normalised[..., ch] = (rgb[..., ch] - offset[:, None]) / gain[:, None]
        gains.append(gain)
    y = aam._project(d_shape, textures, reference).astype(np.float64)
    y_light_free = aam._project(d_shape, normalised.reshape(m, -1), reference).astype(np.float64)
    sp = speech_frames(c.phones(u), m, c.fps)
    pred = np.load(f"{sys.argv[2]}/predictions/SW-DNN/{u}.npy")[:m]
    r_plain.append(sentence_correlation(pred[sp], y[sp]))
    r_normalised.append(sentence_correlation(pred[sp], y_light_free[sp]))
    follows_mouth.append(np.corrcoef(np.mean(gains, 0)[sp], y[sp, 0])[0, 1])
    share.append(((y[sp] - y_light_free[sp]) ** 2).sum() / ((y[sp] - y[sp].mean(0)) ** 2).sum())
print(f"SW-DNN r against GT's y {np.mean(r_plain):.3f}, against the light-normalised y {np.mean(r_normalised):.3f}; "
      f"the light's share of the speech frames' variance {np.mean(share):.2f}; the gain against mode 1 within "
      f"sentences: r = {np.mean(follows_mouth):.2f} +- {np.std(follows_mouth):.2f}")
