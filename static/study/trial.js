// One trial: Play (a user gesture, so sound plays everywhere), no seeking, answers only after `ended`.
(function () {
  "use strict";
  var video = document.getElementById("clip");
  var play = document.getElementById("play");
  var form = document.getElementById("answer");
  var status = document.getElementById("status");
  var answers = form.querySelectorAll("button.answer");
  var endedAt = null;
  var lastTime = 0;
  var sent = false;

  play.addEventListener("click", function () {
    play.disabled = true;
    play.classList.add("hidden");
    status.textContent = "Playing…";
    var started = video.play();
    if (started && started.catch) {
      started.catch(function (err) {
        play.disabled = false;
        play.classList.remove("hidden");
        status.textContent = "The video could not start (" + err.name + "). Press Play again.";
      });
    }
  });
  // No controls are shown; this also undoes any seek attempted another way.
  video.addEventListener("timeupdate", function () { if (!video.seeking) lastTime = video.currentTime; });
  video.addEventListener("seeking", function () {
    if (endedAt === null && Math.abs(video.currentTime - lastTime) > 0.05) video.currentTime = lastTime;
  });
  video.addEventListener("ended", function () {
    endedAt = performance.now();
    document.getElementById("played").value = "1";
    answers.forEach(function (b) { b.disabled = false; });
    status.textContent = "Was this a real recording or synthesised?";
    answers[0].focus();
  });
  video.addEventListener("error", function () {
    status.textContent = "The video could not be loaded. Please reload the page.";
  });
  form.addEventListener("submit", function (event) {
    if (sent || endedAt === null) { event.preventDefault(); return; }
    sent = true;
    document.getElementById("rt_ms").value = String(Math.round(performance.now() - endedAt));
  });
  document.addEventListener("keydown", function (event) {
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    var key = event.key.toLowerCase();
    var target = key === "r" ? answers[0] : key === "s" ? answers[1] : null;
    if (target && !target.disabled) { event.preventDefault(); target.click(); }
  });
  play.focus();
})();
