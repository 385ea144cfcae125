/* The catalog's sorting and filtering; the view is kept in the address (#q=..&sort=..&desc=1&mode=..). */
(function () {
  "use strict";
  var table = document.getElementById("catalog");
  if (!table) { return; }
  var body = table.tBodies[0];
  var rows = Array.prototype.slice.call(body.rows);
  var text = document.getElementById("filter-text");
  var menus = Array.prototype.slice.call(document.querySelectorAll("select[data-column]"));
  var headers = Array.prototype.slice.call(table.tHead.rows[0].cells);
  var shown = document.getElementById("shown");
  var state = { sort: null, desc: false };

  function cell(row, col) { return row.querySelector('td[data-col="' + col + '"]'); }

  function compare(a, b) {
    var x = cell(a, state.sort).getAttribute("data-sort"), y = cell(b, state.sort).getAttribute("data-sort");
    if (x === "" || y === "") { return x === y ? 0 : (x === "" ? 1 : -1); }  /* missing values last */
    var nx = Number(x), ny = Number(y), r;
    if (!isNaN(nx) && !isNaN(ny)) { r = nx - ny; } else { r = x.localeCompare(y); }
    return state.desc ? -r : r;
  }

  function visible(row) {
    var q = text.value.trim().toLowerCase();
    if (q && row.textContent.toLowerCase().indexOf(q) < 0) { return false; }
    return menus.every(function (m) {
      return !m.value || cell(row, m.getAttribute("data-column")).getAttribute("data-value") === m.value;
    });
  }

  function remember() {
    var p = new URLSearchParams();
    if (text.value) { p.set("q", text.value); }
    if (state.sort) { p.set("sort", state.sort); if (state.desc) { p.set("desc", "1"); } }
    menus.forEach(function (m) { if (m.value) { p.set(m.getAttribute("data-column"), m.value); } });
    var hash = p.toString();
    history.replaceState(null, "", hash ? "#" + hash : location.pathname);
  }

  function apply() {
    var order = state.sort ? rows.slice().sort(compare) : rows;
    var n = 0;
    order.forEach(function (row) {
      var on = visible(row);
      row.hidden = !on;
      if (on) { n += 1; }
      body.appendChild(row);
    });
    headers.forEach(function (th) {
      if (th.getAttribute("data-col") === state.sort) {
        th.setAttribute("aria-sort", state.desc ? "descending" : "ascending");
      } else { th.removeAttribute("aria-sort"); }
    });
    shown.textContent = n + " of " + rows.length + " runs shown";
  }

  function sortBy(col) {
    state.desc = state.sort === col ? !state.desc : false;
    state.sort = col;
    apply();
    remember();
  }

  function restore() {
    var p = new URLSearchParams(location.hash.slice(1));
    text.value = p.get("q") || "";
    var col = p.get("sort");
    state.sort = headers.some(function (th) { return th.getAttribute("data-col") === col; }) ? col : null;
    state.desc = p.get("desc") === "1";
    menus.forEach(function (m) { m.value = p.get(m.getAttribute("data-column")) || ""; });
    apply();
  }

  headers.forEach(function (th) {
    th.addEventListener("click", function () { sortBy(th.getAttribute("data-col")); });
    th.addEventListener("keydown", function (e) {
      if (e.key === "Enter" || e.key === " ") { e.preventDefault(); sortBy(th.getAttribute("data-col")); }
    });
  });
  text.addEventListener("input", function () { apply(); remember(); });
  menus.forEach(function (m) { m.addEventListener("change", function () { apply(); remember(); }); });
  window.addEventListener("hashchange", restore);
  restore();
  table.setAttribute("data-ready", "1");
})();
