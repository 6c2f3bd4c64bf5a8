"""The cost of one paint of the live page's face in headless Chromium (software WebGL), two servers side by side.

    python tests/live_draw_bench.py BEFORE_URL AFTER_URL

Each URL is a running `python -m synthesis live CORPUS MODEL` (say, one from a worktree of an earlier
commit): its own face-gl.js draws its own face 60 times (after 20 to warm up), each followed by a one-pixel
read-back so that the draw is finished when it is timed. Prints p50 / p95 in ms, three times.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from playwright.sync_api import sync_playwright  # noqa: E402

from chromium import launch  # noqa: E402

JS = """async () => {
  const { FaceGL } = await import('/static/face-gl.js');
  const [face, blob] = await Promise.all([fetch('/face.json').then(r => r.json()), fetch('/face.bin').then(r => r.arrayBuffer())]);
  const c = document.createElement('canvas'); document.body.appendChild(c);
  const r = FaceGL.create ? await FaceGL.create(c, face, blob) : new FaceGL(c, face, blob);
  const gl = r.gl; const px = new Uint8Array(4); const y = new Float32Array(face.n_params); const times = [];
  for (let k = 0; k < 80; k++) {
    for (let i = 0; i < face.n_params; i++) y[i] = Math.sin(k * 0.3 + i) * 50;
    const t0 = performance.now(); r.draw(y); gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    if (k >= 20) times.push(performance.now() - t0);
  }
  times.sort((a, b) => a - b); return [times[30], times[57]].map(v => +v.toFixed(1));
}"""


def main(before: str, after: str) -> None:
    with sync_playwright() as p:
        browser = launch(p)
        pages = {}
        for name, url in (("before", before), ("after", after)):
            pages[name] = page = browser.new_page()
            page.goto(url + "/")
            page.wait_for_function("window.liveFace !== undefined", timeout=60000)
        for _ in range(3):
            print(" ".join(f"{n} p50/p95 {page.evaluate(JS)} ms" for n, page in pages.items()), flush=True)
        browser.close()


if __name__ == "__main__":
    main(*sys.argv[1:3])
