// Refresh the live counts every 10 s without reloading the page (forms keep what was typed).
(function () {
  "use strict";
  var live = document.getElementById("live");
  if (!live) return;
  setInterval(function () {
    fetch(live.dataset.url, { credentials: "same-origin" })
      .then(function (r) { return r.ok ? r.text() : null; })
      .then(function (html) { if (html !== null) live.innerHTML = html; })
      .catch(function () {});
  }, 10000);
})();
