// The dashboard's behaviour, kept out of the pages so the content security policy forbids inline script.
(function () {
  "use strict";
  // Forms that remove data ask first: <form data-confirm="question">.
  document.querySelectorAll("form[data-confirm]").forEach(function (form) {
    form.addEventListener("submit", function (event) {
      if (!window.confirm(form.dataset.confirm)) event.preventDefault();
    });
  });

  // Refresh the live counts every 10 s without reloading the page (forms keep what was typed).
  var live = document.getElementById("live");
  if (!live) return;
  setInterval(function () {
    fetch(live.dataset.url, { credentials: "same-origin" })
      .then(function (r) { return r.ok ? r.text() : null; })
      .then(function (html) { if (html !== null) live.innerHTML = html; })
      .catch(function () {});
  }, 10000);
})();
