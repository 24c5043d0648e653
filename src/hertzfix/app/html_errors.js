// hertzfix plan page: report script errors on the page itself (installed before any other script).
(function () {
  "use strict";
  window.hertzfixErrors = [];
  function report(message) {
    window.hertzfixErrors.push(message);
    var show = function () {
      var box = document.getElementById("page-errors");
      if (!box) {
        box = document.createElement("div");
        box.id = "page-errors";
        document.body.insertBefore(box, document.body.firstChild);
      }
      box.textContent = "page script error: " + window.hertzfixErrors.join(" | ");
      document.body.setAttribute("data-status", "error");
    };
    if (document.body) { show(); } else { document.addEventListener("DOMContentLoaded", show); }
  }
  window.addEventListener("error", function (e) { report(String(e.message || e)); });
  window.addEventListener("unhandledrejection", function (e) { report(String(e.reason)); });
})();
