// One trial page, in any paradigm: each video starts from its own Play button (a user gesture, so sound
// plays everywhere), with no seeking. Answer buttons wait until every video has played to its end; on a
// MUSHRA page each slider waits for its own video, videos may be replayed, and Next waits until every
// slider has been moved. The reaction time runs from the last first end to the answer. What the page
// says comes in its language from the status line's data-* attributes; each video's state (playing,
// paused, ended, answers enabled) goes to the aria-live status line, and the focus follows the task.
(function () {
  "use strict";
  var S = document.getElementById("status").dataset;  // the page's words (views.script_strings)
  var form = document.getElementById("answer");
  var status = document.getElementById("status");
  var replay = form.dataset.replay === "1";
  var videos = Array.prototype.slice.call(document.querySelectorAll("video.clip"));
  var required = videos.filter(function (v) { return !v.classList.contains("optional"); });
  var answers = form.querySelectorAll("button.answer");
  var sliders = Array.prototype.slice.call(form.querySelectorAll("input[type=range]"));
  var next = document.getElementById("next");
  var ended = {};
  var moved = {};
  var readyAt = null;
  var sent = false;

  function say(text, values) {
    return text.replace(/%\((\w+)\)s/g, function (_, name) { return values[name]; });
  }
  function playButton(video) { return document.querySelector("button.play[data-for='" + video.id + "']"); }
  function allEnded() { return required.every(function (v) { return ended[v.id]; }); }
  function allMoved() { return sliders.every(function (s) { return moved[s.name]; }); }

  function tell(text) { if (status.textContent !== text) status.textContent = text; }  // said once, not per key

  // ``done``: what was just said of a video (its end), to which what happens now is added
  function update(done) {
    if (allEnded() && readyAt === null) {
      readyAt = performance.now();
      document.getElementById("played").value = "1";
    }
    if (sliders.length) {
      next.disabled = !(allEnded() && allMoved());
      var now = allEnded() ? (allMoved() ? S.pressNext : S.moveSliders) : "";
      tell(done ? (done + " " + now).trim() : now || status.textContent);
      return;
    }
    if (allEnded()) {
      answers.forEach(function (b) { b.disabled = false; });
      tell(done + " " + S.answersEnabled + " " + status.dataset.question);
      answers[0].focus();
    } else if (done) {
      tell(done + " " + S.playOther);
      playButton(required.filter(function (v) { return !ended[v.id]; })[0]).focus();
    }
  }

  videos.forEach(function (video) {
    var play = playButton(video);
    var name = { video: video.getAttribute("aria-label") };
    var lastTime = 0;
    play.addEventListener("click", function () {
      videos.forEach(function (other) { if (other !== video && !other.paused) other.pause(); });
      play.disabled = true;
      play.classList.add("hidden");
      video.focus();  // the button is gone while the video plays: the focus stays where it was, on the video
      tell(say(S.playing, name));
      if (video.ended) { video.currentTime = 0; lastTime = 0; }
      var started = video.play();
      if (started && started.catch) {
        started.catch(function (err) {
          play.disabled = false;
          play.classList.remove("hidden");
          play.focus();
          tell(say(S.couldNotStart, { error: err.name }));
        });
      }
    });
    // No controls are shown; this also undoes any seek attempted another way (a replay starts at 0).
    video.addEventListener("timeupdate", function () { if (!video.seeking) lastTime = video.currentTime; });
    video.addEventListener("seeking", function () {
      if (video.currentTime !== 0 && Math.abs(video.currentTime - lastTime) > 0.05) video.currentTime = lastTime;
    });
    video.addEventListener("pause", function () {
      if (video.ended) return;
      play.disabled = false;
      play.classList.remove("hidden");
      play.textContent = S.resume;
      // paused by another video's Play: that one's "playing" is what the status line says
      if (!videos.some(function (other) { return other !== video && !other.paused; })) tell(say(S.paused, name));
    });
    video.addEventListener("ended", function () {
      var first = !ended[video.id];
      ended[video.id] = true;
      if (replay) { play.disabled = false; play.classList.remove("hidden"); play.textContent = S.replay; }
      var slider = sliders.filter(function (s) { return s.dataset.for === video.id; })[0];
      var done = say(S.ended, name) + (slider && first ? " " + S.rateIt : "");
      if (slider) { slider.disabled = false; slider.focus(); } else if (replay) play.focus();
      update(done);
    });
    video.addEventListener("error", function () {
      tell(S.couldNotLoad);
    });
  });
  sliders.forEach(function (slider) {
    slider.addEventListener("input", function () {
      moved[slider.name] = true;
      document.getElementById(slider.dataset.value).textContent = slider.value;
      update(null);
    });
  });
  form.addEventListener("submit", function (event) {
    if (sent || readyAt === null || (sliders.length && !allMoved())) { event.preventDefault(); return; }
    sent = true;
    document.getElementById("rt_ms").value = String(Math.round(performance.now() - readyAt));
  });
  document.addEventListener("keydown", function (event) {
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    var key = event.key.toLowerCase();
    answers.forEach(function (b) {
      if (b.dataset.key === key && !b.disabled) { event.preventDefault(); b.click(); }
    });
  });
  var first = document.querySelector("button.play");
  if (first) first.focus();
})();
