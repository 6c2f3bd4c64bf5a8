// The sound check: the browser makes the tones (Web Audio), so no file can be read to find their number;
// the answer field opens only once the last tone has really played through the audio graph. What it says
// comes in the page's language from the status line's data-* attributes.
(function () {
  "use strict";
  var S = document.getElementById("sound-status").dataset;  // the page's words (views.script_strings)
  var box = document.getElementById("sound-check");
  var play = document.getElementById("sound-play");
  var heard = document.getElementById("id_heard");
  var submit = document.getElementById("sound-submit");
  var status = document.getElementById("sound-status");
  var tones = parseInt(box.dataset.tones, 10);
  var PITCHES = [523.25, 659.25, 783.99, 587.33, 698.46];  // Hz, C5 E5 G5 D5 F5
  var TONE = 0.22, LEVEL = 0.2;  // s, linear gain
  var GAPS = [0.35, 0.5, 0.3, 0.45, 0.4, 0.55];  // s between tones, uneven so that counting needs listening

  var playing = false;

  play.addEventListener("click", function () {
    if (playing) return;
    var Context = window.AudioContext || window.webkitAudioContext;
    if (!Context) {
      status.textContent = S.noAudio;
      return;
    }
    var ctx = new Context();
    // not disabled while the tones play: a disabled button would drop the keyboard's focus to the page
    playing = true;
    play.setAttribute("aria-disabled", "true");
    status.textContent = S.listen;
    var t = ctx.currentTime + 0.3, last = null;
    for (var i = 0; i < tones; i++) {
      var osc = ctx.createOscillator(), gain = ctx.createGain();
      osc.frequency.value = PITCHES[i % PITCHES.length];
      gain.gain.setValueAtTime(0, t);
      gain.gain.linearRampToValueAtTime(LEVEL, t + 0.02);  // ramps: no clicks that could be counted
      gain.gain.setValueAtTime(LEVEL, t + TONE - 0.03);
      gain.gain.linearRampToValueAtTime(0, t + TONE);
      osc.connect(gain);
      gain.connect(ctx.destination);
      osc.start(t);
      osc.stop(t + TONE);
      last = osc;
      t += TONE + GAPS[i % GAPS.length];
    }
    last.addEventListener("ended", function () {
      ctx.close();
      document.getElementById("sound-played").value = "1";
      heard.disabled = false;
      submit.disabled = false;
      playing = false;
      play.removeAttribute("aria-disabled");
      play.textContent = S.playAgain;
      status.textContent = S.howMany;
      heard.focus();
    });
  });
  play.focus();
})();
