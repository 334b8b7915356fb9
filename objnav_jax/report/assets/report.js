// objnav-jax report: sortable tables, the episode table (filters, sorting, episode view) and
// links of the form #failure=<reason> and #episode=<row>. No network, no dependencies.
"use strict";

const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
const num = (v, d = 3) => (v === null || v === undefined ? "-" : typeof v === "number" ? v.toFixed(d) : String(v));

function sortValue(text) {
  const x = parseFloat(text);
  return Number.isNaN(x) ? text.toLowerCase() : x;
}

function compare(a, b) {
  if (typeof a === typeof b) return a < b ? -1 : a > b ? 1 : 0;
  return typeof a === "number" ? -1 : 1;
}

function toggleOrder(th) {
  const desc = th.classList.contains("asc");
  th.parentNode.querySelectorAll("th").forEach((h) => h.classList.remove("asc", "desc"));
  th.classList.add(desc ? "desc" : "asc");
  return desc ? -1 : 1;
}

// generic tables: click a header to sort by its column
document.querySelectorAll("table.sortable").forEach((table) => {
  table.querySelectorAll("th").forEach((th, col) => {
    th.addEventListener("click", () => {
      const order = toggleOrder(th);
      const body = table.tBodies[0];
      const rows = Array.from(body.rows);
      rows.sort((a, b) => order * compare(sortValue(a.cells[col].textContent), sortValue(b.cells[col].textContent)));
      rows.forEach((r) => body.appendChild(r));
    });
  });
});

function episodeTable(data) {
  const table = document.getElementById("episode-table");
  const body = table.tBodies[0];
  const keys = Array.from(table.querySelectorAll("th")).map((th) => th.dataset.key);
  const cell = (r, k) => {
    if (k === "ok") return `<td class="${r.ok ? "ok" : "bad"}">${r.ok ? "yes" : "no"}</td>`;
    const v = r[k];
    return typeof v === "number" ? `<td class=num>${num(v, Number.isInteger(v) ? 0 : 3)}</td>` : `<td>${esc(v ?? "-")}</td>`;
  };
  body.innerHTML = data.map((r) => `<tr data-i="${r.i}">${keys.map((k) => cell(r, k)).join("")}</tr>`).join("");
  const trs = Array.from(body.rows);

  const selects = {};
  document.querySelectorAll("select[data-filter]").forEach((sel) => {
    const key = sel.dataset.filter;
    const opts = key === "outcome" ? ["success", "failure"] : [...new Set(data.map((r) => r[key]).filter((v) => v !== ""))].sort();
    sel.insertAdjacentHTML("beforeend", opts.map((o) => `<option value="${esc(o)}">${esc(o)}</option>`).join(""));
    sel.addEventListener("change", applyFilters);
    selects[key] = sel;
  });

  function applyFilters() {
    let shown = 0;
    data.forEach((r, i) => {
      const visible = Object.entries(selects).every(([key, sel]) => {
        if (!sel.value) return true;
        if (key === "outcome") return (sel.value === "success") === r.ok;
        return String(r[key]) === sel.value;
      });
      trs[i].hidden = !visible;
      shown += visible;
    });
    document.getElementById("shown").textContent = `${shown} of ${data.length} episodes shown`;
  }

  table.querySelectorAll("th").forEach((th) => {
    th.addEventListener("click", () => {
      const order = toggleOrder(th);
      const k = th.dataset.key;
      const val = (r) => (k === "ok" ? Number(r.ok) : r[k] === null ? -Infinity : r[k]);
      const order_ = data.map((r, i) => i).sort((a, b) => order * compare(val(data[a]), val(data[b])));
      order_.forEach((i) => body.appendChild(trs[i]));
    });
  });

  let chosenTrace = null;
  function open(i) {
    const r = data[i];
    if (!r) return;
    trs.forEach((tr) => tr.classList.remove("chosen"));
    trs[i].classList.add("chosen");
    const fields = [["episode", r.key], ["category", r.cat], ["success", r.ok ? "yes" : "no"], ["failure", r.reason || "-"],
      ["SPL", num(r.spl)], ["SoftSPL", num(r.soft)], ["distance to goal (m)", num(r.dtg)], ["shortest path (m)", num(r.geo)],
      ["steps", r.steps], ["path length (m)", num(r.path)], ["collisions", num(r.coll, 0)]];
    let html = `<h3>Episode ${esc(r.key)}</h3><table>${fields.map(([k, v]) => `<tr><th>${esc(k)}</th><td>${esc(v)}</td></tr>`).join("")}</table>`;
    if (r.media.png) html += `<h4>Final map</h4><img class=episode-img alt="map of ${esc(r.key)}" src="${r.media.png}">`;
    if (r.media.gif) html += `<h4>Animation</h4><img class=episode-img alt="animation of ${esc(r.key)}" src="${r.media.gif}">`;
    if (r.media.mp4) html += `<h4>Animation</h4><video controls src="${r.media.mp4}"></video>`;
    if (!r.media.png && !r.media.gif && !r.media.mp4) html += `<p class=note>No picture of this episode in the run folder.</p>`;
    html += `<h4>Trajectory (x, z in m; ${r.traj.length} positions)</h4><div class=traj>${r.traj.map((p) => `(${p[0]}, ${p[1]})`).join(" → ")}</div>`;
    if (r.vlm.length) html += `<h4>VLM replies (${r.vlm.length})</h4><pre>${esc(r.vlm.map((e) => JSON.stringify(e)).join("\n"))}</pre>`;
    if (!r.trace) html += `<p class=note>This record has no distance-to-goal trace.</p>`;
    document.getElementById("episode-body").innerHTML = html;
    if (chosenTrace) chosenTrace.classList.remove("chosen");
    chosenTrace = document.getElementById(`trace-${i}`);
    if (chosenTrace) {
      chosenTrace.classList.add("chosen");
      chosenTrace.parentNode.appendChild(chosenTrace);
    }
  }
  body.addEventListener("click", (ev) => {
    const tr = ev.target.closest("tr");
    if (!tr) return;
    open(Number(tr.dataset.i));
    history.replaceState(null, "", `#episode=${tr.dataset.i}`);
  });

  function followHash() {
    const [what, value] = decodeURIComponent(location.hash.slice(1)).split("=");
    if (what === "failure" && selects.fail) {
      Object.values(selects).forEach((s) => (s.value = ""));
      selects.fail.value = value;
      applyFilters();
      document.getElementById("episodes").scrollIntoView();
    } else if (what === "episode") {
      open(Number(value));
    }
  }
  window.addEventListener("hashchange", followHash);
  applyFilters();
  followHash();
  return { applyFilters, open };
}

const dataElement = document.getElementById("episodes-data");
if (dataElement) window.report = episodeTable(JSON.parse(dataElement.textContent));
