// sidebands page: send a recording to POST v1/diagnoses?include=spectrum and show the report.
// Plain script, no build step, no other host: the spectrum is drawn here as inline SVG from the
// report's `spectrum` (bin orders and amplitudes, each family's candidate lines).
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const SVG = "http://www.w3.org/2000/svg";
  // Member colours as diagnostics.plot (orange sun, green ring, red planet), dark enough for text.
  const COLOUR = { sun: "#b45300", ring: "#23772f", planet: "#c01f1f" };
  const SYMBOL = { sun: "s", ring: "r", planet: "p" };
  // The formats read, in words: the service writes them into the page from its one table.
  const FORMATS = document.body.dataset.formats || "a recording format the service reads";
  const STATUS_WORDS = {
    400: "malformed request", 401: "API key missing or wrong", 413: "upload too large",
    415: `not a recording in a format read (${FORMATS})`, 422: "content cannot be used", 500: "internal error",
    503: "service busy or starting", 504: "took too long",
  };
  const MODULATION = { am: "AM (amplitude modulation)", fm: "FM (frequency modulation)",
    "am+fm": "AM+FM (amplitude and frequency modulation)" };
  const METHOD = { "sideband-family": "its sideband family", "baseline-change": "the change against the baseline" };
  const MAX_CALLOUTS = 12; // more labels than this would not be read; the table lists every line
  const LABEL_FONT = 12; // px, the line labels

  let recording = null; // the File to send
  let drawn = null; // the report drawn and the width it was drawn at
  let resizeTimer = 0;
  window.addEventListener("resize", () => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      const width = $("spectrum-holder").clientWidth;
      if (drawn && !$("results").hidden && Math.abs(width - drawn.width) > 16) drawSpectrum(drawn.report);
    }, 150);
  });
  const defaultGearset = $("gearset").value;

  // -- choosing the inputs ---------------------------------------------------------------------

  function chooseRecording(file) {
    recording = file;
    const zone = $("drop-zone");
    zone.classList.add("chosen");
    $("drop-chosen").textContent = `Chosen: ${file.name} (${formatBytes(file.size)})`;
    // A CSV never carries its gear set; an MCAP written by `sidebands simulate` does.
    const fromRecording = carriesGearset(file);
    $(fromRecording ? "gearset-from-recording" : "gearset-from-text").checked = true;
    $("gearset-confirm").checked = false; // a confirmation is of one recording's gear set
    updateExampleNote();
    setStatus(`Recording chosen: ${file.name}; gear set ${fromRecording ? "from the recording" : "from the text"}` +
      (needsGearsetConfirmation() ? ", which is only the bundled example's: edit it or confirm it." : "."));
  }

  function carriesGearset(file) { return /\.mcap$/i.test(file.name); }

  // A recording without its gear set, diagnosed with the untouched example's, would be read with
  // another gearbox's teeth and speed: the person edits the gear set or says it is the right one.
  function needsGearsetConfirmation() {
    return Boolean(recording) && !carriesGearset(recording) &&
      document.querySelector('input[name="gearset-source"]:checked').value === "text" &&
      $("gearset").value.trim() === defaultGearset.trim();
  }

  function updateExampleNote() { $("gearset-example-note").hidden = !needsGearsetConfirmation(); }

  function formatBytes(n) {
    if (n < 1024) return `${n} bytes`;
    if (n < 1024 * 1024) return `${(n / 1024).toFixed(1)} kB`;
    return `${(n / 1024 / 1024).toFixed(1)} MB`;
  }

  const zone = $("drop-zone");
  const fileInput = $("file");
  zone.addEventListener("click", () => fileInput.click());
  zone.addEventListener("keydown", (ev) => {
    if (ev.key === "Enter" || ev.key === " ") { ev.preventDefault(); fileInput.click(); }
  });
  fileInput.addEventListener("change", () => { if (fileInput.files[0]) chooseRecording(fileInput.files[0]); });
  for (const type of ["dragenter", "dragover"]) {
    zone.addEventListener(type, (ev) => { ev.preventDefault(); zone.classList.add("dragover"); });
  }
  for (const type of ["dragleave", "drop"]) {
    zone.addEventListener(type, () => zone.classList.remove("dragover"));
  }
  zone.addEventListener("drop", (ev) => {
    ev.preventDefault();
    const file = ev.dataTransfer && ev.dataTransfer.files[0];
    if (file) chooseRecording(file);
  });
  // A file dropped beside the zone must not make the browser leave the page to show it.
  window.addEventListener("dragover", (ev) => ev.preventDefault());
  window.addEventListener("drop", (ev) => ev.preventDefault());

  $("use-example").addEventListener("click", async (ev) => {
    const button = ev.currentTarget;
    clearError();
    setStatus("Fetching the bundled example …");
    let response;
    try {
      response = await fetch(button.dataset.href);
    } catch (err) {
      showProblem("The bundled example could not be fetched", `${err.message}: is the service still running?`);
      return;
    }
    if (!response.ok) {
      showProblem(`The bundled example could not be fetched (${response.status})`,
        "This installation does not ship examples/recordings/planet1-runout.mcap; choose a recording instead.");
      return;
    }
    chooseRecording(new File([await response.blob()], button.dataset.name));
    await submit();
  });

  const baselineInput = $("baseline");
  baselineInput.addEventListener("change", () => { $("clear-baseline").hidden = !baselineInput.files.length; });
  $("clear-baseline").addEventListener("click", () => {
    baselineInput.value = "";
    $("clear-baseline").hidden = true;
    baselineInput.focus();
    setStatus("Baseline removed.");
  });

  $("reset-gearset").addEventListener("click", () => {
    $("gearset").value = defaultGearset;
    $("gearset-from-text").checked = true;
    $("gearset-confirm").checked = false;
    updateExampleNote();
    setStatus("Gear set restored to the bundled example's.");
  });
  $("gearset").addEventListener("input", updateExampleNote);
  for (const radio of document.querySelectorAll('input[name="gearset-source"]')) {
    radio.addEventListener("change", updateExampleNote);
  }
  $("gearset").addEventListener("keydown", (ev) => {
    if (ev.key === "Enter" && (ev.ctrlKey || ev.metaKey)) { ev.preventDefault(); submit(); }
  });
  $("diagnose-form").addEventListener("submit", (ev) => { ev.preventDefault(); submit(); });

  // -- sending ---------------------------------------------------------------------------------

  async function submit() {
    clearError();
    if (!recording) {
      showProblem("No recording chosen",
        `Drop a recording (${FORMATS}) on the drop zone, choose one with Enter or Space on it, or press “Diagnose the bundled example”.`);
      zone.focus();
      return;
    }
    if (needsGearsetConfirmation() && !$("gearset-confirm").checked) {
      updateExampleNote();
      showProblem(`${recording.name} carries no gear set, and the one in the form is only the bundled example's`,
        "Edit the gear set to the gearbox that was recorded, or tick “The gear set below is the recorded gearbox's”; " +
        "nothing was sent.");
      $("gearset-confirm").focus();
      return;
    }
    const form = new FormData();
    form.append("file", recording, recording.name);
    if (document.querySelector('input[name="gearset-source"]:checked').value === "text") {
      const text = $("gearset").value;
      if (text.trim()) form.append("gearset", text);
    }
    const baseline = baselineInput.files[0];
    if (baseline) form.append("baseline", baseline, baseline.name);
    for (const [id, field] of [["sample-rate", "sample_rate_hz"], ["channel", "channel"],
                               ["tachometer-channel", "tachometer_channel"], ["units", "units"]]) {
      const value = $(id).value.trim();
      if (value) form.append(field, value);
    }
    const headers = {};
    const key = $("api-key").value.trim();
    if (key) headers["X-API-Key"] = key;

    const name = recording.name;
    busy(true);
    setStatus(`Diagnosing ${name} …`);
    const started = performance.now();
    let response, text;
    try {
      response = await fetch("v1/diagnoses?include=spectrum", { method: "POST", body: form, headers });
      text = await response.text();
    } catch (err) {
      busy(false);
      showProblem(`No answer for ${name}`,
        `The connection closed before the service answered (${err.message}). A file over the service's upload limit ` +
        "(SIDEBANDS_MAX_UPLOAD_MB) is cut off like this; otherwise check that the service is running.");
      failed("Diagnosis failed: no answer.");
      return;
    }
    busy(false);
    let body = null;
    try { body = JSON.parse(text); } catch { /* not JSON: shown as text below */ }
    if (!response.ok) {
      const detail = body && typeof body.detail === "string" ? body.detail : (text.trim().slice(0, 400) || response.statusText);
      const words = STATUS_WORDS[response.status] || response.statusText;
      showProblem(`The service did not diagnose ${name}: ${response.status}, ${words}`, detail,
        body && body.request_id, response.headers.get("Retry-After"));
      failed(`Diagnosis failed (${response.status}).`);
      return;
    }
    if (!body || !Array.isArray(body.attributions)) {
      showProblem(`Unexpected answer for ${name}`, `Not a diagnosis report: ${text.slice(0, 200)}`);
      failed("Diagnosis failed.");
      return;
    }
    const seconds = (performance.now() - started) / 1000;
    showReport(body, name);
    setStatus(`Done in ${seconds.toFixed(1)} s. ${body.attributions.length ? "Faulty" : "Healthy"}: ${verdictText(body)}.`);
    $("results-title").focus();
  }

  function busy(on) {
    $("submit").disabled = on;
    $("use-example").disabled = on;
    $("results").setAttribute("aria-busy", on ? "true" : "false");
  }

  function setStatus(text) { $("status").textContent = text; }

  function clearError() { const box = $("error"); box.hidden = true; box.replaceChildren(); }

  // The results of an earlier request must not stand under an error about this one.
  function failed(status) { $("results").hidden = true; setStatus(status); }

  // An error in words: a heading line, the server's `detail` as it came, and the request id.
  function showProblem(title, detail, requestId, retryAfter) {
    const box = $("error");
    box.replaceChildren(
      node("strong", { class: "title" }, title),
      node("p", { class: "detail" }, detail));
    if (retryAfter) box.append(node("p", {}, `Retry after ${retryAfter} s.`));
    if (requestId) box.append(node("p", { class: "request-id" }, `Request id ${requestId} (in the service's access log).`));
    box.hidden = false;
  }

  // -- the report ------------------------------------------------------------------------------

  function memberName(a) { return a.planet == null ? a.source : `${a.source} ${a.planet}`; }

  function verdictText(report) {
    if (!report.attributions.length) return report.healthy_qualification || "no member judged faulty";
    return report.attributions.map((a) =>
      `${memberName(a)}, ${MODULATION[a.modulation] || a.modulation}, confidence ${pct(a.confidence)}` +
      `, from ${METHOD[a.method] || a.method}` +
      ((a.coincides_with || []).length ? ` (family coincides with the ${a.coincides_with.join(" and ")}` +
        `${a.decided_by ? `; decided by the ${a.decided_by}` : ": split"})` : "")).join("; ");
  }

  // What the report says of a member, for every place the page says it (legend, the family's
  // row under the spectrum, the families table): from its attributions, `unjudged` and
  // `judged_members`, the facts the verdict is made of. A family's `judgeable` says only whether
  // its run-out moves lines off the healthy grid; a held member is judged against a baseline.
  function memberStatus(report, member) {
    const attributed = report.attributions.find((a) => a.source === member);
    if (attributed) {
      return { key: "faulty", words: `faulty, from ${METHOD[attributed.method] || attributed.method || "its sideband family"}` };
    }
    const unjudged = (report.unjudged || []).find((u) => u.member === member);
    if (unjudged || !(report.judged_members || []).includes(member)) {
      return { key: "unjudged", words: "not judgeable from this record" };
    }
    const family = (report.families || []).find((f) => f.member === member);
    if (family && !family.judgeable) return { key: "healthy", words: "judged against the baseline: no change" };
    return { key: "healthy", words: family && family.detection_rule ? "detected, not attributed" : "not detected" };
  }

  function pct(x) { return `${+(100 * x).toFixed(1)} %`; }
  function sig(x, digits = 3) { return x == null ? "–" : Number(x).toPrecision(digits); }
  function fixed(x, digits) { return x == null ? "–" : Number(x).toFixed(digits); }

  function showReport(report, name) {
    $("results").hidden = false; // before drawing: text is measured to place the labels
    $("results-title").textContent = `Diagnosis of ${name}`;
    const verdict = $("verdict");
    verdict.className = `verdict ${report.attributions.length ? "faulty" : "healthy"}`;
    verdict.replaceChildren(node("strong", {}, report.attributions.length ? "Faulty: " : "Healthy: "),
      verdictText(report) + ".");
    drawSpectrum(report);
    attributionTable(report);
    notes(report);
    familiesTable(report);
    indicatorsTable(report);
    recordTable(report);
    downloads(report, name);
  }

  function attributionTable(report) {
    const holder = $("attributions");
    if (!report.attributions.length) {
      holder.replaceChildren(node("p", { class: "none" }, "No member judged faulty."));
      return;
    }
    const table = node("table", { id: "attribution-table" },
      node("caption", {}, "Most confident first; evidence is the lines the judgement rests on."),
      node("thead", {}, row("th", ["Source", "Planet", "Confidence", "Modulation", "Method", "Evidence"])));
    const body = node("tbody");
    for (const a of report.attributions) {
      const planet = node("td", {}, a.planet == null ? "–" : String(a.planet));
      if (a.planet_shares) {
        // Each planet's share of the family in its planet-pass window (Eq. 16): why this planet.
        planet.append(node("div", { class: "hint shares", title: "share of the family in each planet's pass window" },
          "window shares", ...a.planet_shares.map((s, i) => node("div", {}, `P${i + 1} ${Math.round(100 * s)} %`))));
      }
      const modulation = node("td", { title: MODULATION[a.modulation] || a.modulation }, a.modulation.toUpperCase());
      if (a.fm_fraction != null) modulation.append(node("div", { class: "hint fm-share" }, `FM share ${pct(a.fm_fraction)}`));
      const evidence = node("table", { class: "evidence" },
        node("thead", {}, row("th", ["order", "family", "amplitude (m/s²)", "SNR (dB)"], [1, 0, 1, 1])),
        node("tbody", {}, ...a.evidence.map((e) =>
          row("td", [fixed(e.order, 3), e.family, sig(e.amplitude), fixed(e.snr_db, 1)], [1, 0, 1, 1]))));
      const tr = node("tr", { class: "attribution", "data-source": a.source, "data-planet": a.planet == null ? "" : String(a.planet) },
        node("td", { class: `member m-${a.source}` }, a.source), planet,
        node("td", { class: "num" }, pct(a.confidence)), modulation,
        node("td", {}, a.method || "sideband-family"),
        node("td", {}, a.evidence.length ? evidence : "–"));
      body.append(tr);
    }
    table.append(body);
    holder.replaceChildren(table);
  }

  function notes(report) {
    const items = [
      ...report.warnings.map((w) => node("li", { class: "warning" }, node("strong", {}, "Warning: "), w)),
      ...(report.unjudged || []).map((u) => node("li", { class: "unjudged" },
        node("strong", {}, `Cannot be judged: ${u.member}. `), u.reason)),
      ...report.ambiguities.map((w) => node("li", { class: "ambiguity" }, node("strong", {}, "Ambiguity: "), w)),
      ...(report.known_lines || []).filter((k) => k.explains.length).map((k) => node("li",
        { class: "known-line" }, node("strong", {}, `Known line: ${k.label}`),
        ` at order ${fixed(k.order, 3)} (${k.source}), not evidence; it explains ${k.explains.join(", ")}.`)),
    ];
    $("notes").replaceChildren(items.length ? node("ul", { class: "notes" }, ...items)
      : node("p", { class: "none" }, "None."));
  }

  function familiesTable(report) {
    const judged = (f) => memberStatus(report, f.member).key === "unjudged" ? "no"
      : f.judgeable ? "yes" : "yes, against the baseline";
    const rows = (report.families || []).map((f) => row("td", [
      node("span", { class: `member m-${f.member}` }, f.member), fixed(f.order, 3),
      judged(f), String(f.lines_tested), String(f.lines_significant),
      fixed(f.strongest_snr_db, 1), sig(f.energy_ratio)], [0, 1, 0, 1, 1, 1, 1]));
    for (const [i, f] of (report.families || []).entries()) rows[i].dataset.member = f.member;
    $("families").replaceChildren(rows.length ? node("table", {},
      node("thead", {}, row("th", ["Member", "order H/c", "judged", "lines tested", "significant",
        "strongest SNR (dB)", "energy ratio"], [0, 1, 0, 1, 1, 1, 1])),
      node("tbody", {}, ...rows)) : node("p", { class: "none" }, "Not in this report."));
  }

  function indicatorsTable(report) {
    const names = { rms: "RMS (m/s²)", kurtosis: "kurtosis", crest_factor: "crest factor", fm0: "FM0",
      fm4: "FM4", m6a: "M6A", m8a: "M8A", energy_ratio: "energy ratio" };
    const rows = Object.entries(report.indicators).map(([k, v]) => row("td", [names[k] || k, sig(v, 4)], [0, 1]));
    $("indicators").replaceChildren(node("table", {},
      node("caption", {}, "Of the synchronous average."), node("tbody", {}, ...rows)));
  }

  function recordTable(report) {
    const r = report.record, o = report.orders;
    const rows = [
      ["format", r.format], ["sample rate", `${r.sample_rate_hz} Hz`], ["duration", `${fixed(r.duration_s, 2)} s`],
      [`${r.reference_shaft} revolutions`, fixed(r.carrier_revolutions, 1)], ["speed from", r.speed_source],
      ["mesh order H_m", fixed(o.mesh, 3)], ["planet pass", fixed(o.planet_pass, 3)],
    ];
    $("record").replaceChildren(node("table", {}, node("tbody", {}, ...rows.map((x) => row("td", x, [0, 1])))));
  }

  function downloads(report, name) {
    const stem = name.replace(/\.[^.]*$/, "");
    const { spectrum, ...contract } = report;
    const link = (obj, file, text) => {
      const url = URL.createObjectURL(new Blob([JSON.stringify(obj, null, 2) + "\n"], { type: "application/json" }));
      return node("li", {}, node("a", { href: url, download: file, id: `download-${file.includes("spectrum") ? "spectrum" : "report"}` }, text));
    };
    for (const a of $("downloads").querySelectorAll("a")) URL.revokeObjectURL(a.href);
    $("downloads").replaceChildren(
      link(contract, `${stem}-diagnosis.json`, "The JSON report, without the spectrum (what POST /v1/diagnoses answers)"),
      link(report, `${stem}-diagnosis-spectrum.json`, "The same with the spectrum and each family's lines (include=spectrum)"));
    void spectrum;
  }

  // -- the spectrum ----------------------------------------------------------------------------

  function drawSpectrum(report) {
    const holder = $("spectrum-holder");
    holder.replaceChildren();
    const spec = report.spectrum;
    if (!spec || !spec.orders || spec.orders.length < 2) {
      holder.append(node("p", { class: "none" }, "The answer carries no spectrum to draw."));
      return;
    }
    const xs = spec.orders, ys = spec.amplitudes, n = xs.length;
    // Drawn in CSS pixels at the holder's width (text stays at its size on any screen; labels
    // that no longer fit get shorter), redrawn when the window is resized.
    const W = Math.max(560, Math.round(holder.clientWidth || 1000));
    const left = 74, right = 14, plotW = W - left - right;
    drawn = { report, width: W };
    const x0 = xs[0], x1 = xs[n - 1];
    const X = (o) => left + ((o - x0) / (x1 - x0)) * plotW;

    // Floor of the log axis as diagnostics.plot: 1 % of the median bin, at most 7 decades under the peak.
    const sorted = Float64Array.from(ys).sort();
    const ymax = sorted[n - 1] > 0 ? sorted[n - 1] : 1;
    const floor = Math.max(sorted[n >> 1] * 1e-2, ymax * 1e-7, 1e-30);
    const dLo = Math.floor(Math.log10(floor) + 1e-9), dHi = Math.ceil(Math.log10(ymax * 2));

    const svg = svgNode("svg", { id: "spectrum", viewBox: `0 0 ${W} 600`, role: "img",
      "aria-labelledby": "spectrum-title spectrum-desc", "font-size": 13, width: W,
      "font-family": "system-ui, 'DejaVu Sans', sans-serif" });
    holder.append(svg); // in the page, so label widths can be measured

    // The labelled lines: every attribution's evidence within the band, strongest first.
    const seen = new Set();
    let callouts = [];
    for (const a of report.attributions) {
      for (const e of a.evidence) {
        const k = e.order.toFixed(4);
        if (e.order <= x0 || e.order >= x1 || seen.has(k)) continue;
        seen.add(k);
        callouts.push({ ...e, member: a.source });
      }
    }
    callouts.sort((a, b) => b.snr_db - a.snr_db);
    const omitted = Math.max(0, callouts.length - MAX_CALLOUTS);
    callouts = callouts.slice(0, MAX_CALLOUTS);
    const measure = svgNode("text", { "font-size": LABEL_FONT }, svg);
    const textWidth = (text) => { measure.textContent = text; return measure.getComputedTextLength() || 6.5 * text.length; };
    for (const c of callouts) {
      c.x = X(c.order);
      c.top = c.order.toFixed(3);
      c.full = Math.max(textWidth(c.top), textWidth(c.family)) + 8;
      c.compact = textWidth(c.top) + 8;
    }
    measure.remove();
    const { placed, compact } = layoutCallouts(callouts, left, left + plotW);
    const labelled = placed.length;

    const LABEL_H = compact ? 19 : 33, labelTop = 8, FAN_H = 36;
    const labelBottom = labelTop + (placed.length ? LABEL_H : 0);
    const top = labelBottom + (placed.length ? FAN_H : 8), plotH = 300, bottom = top + plotH;
    const Yaxis = (a) => top + ((dHi - Math.log10(a)) / (dHi - dLo)) * plotH;
    const Y = (a) => Yaxis(Math.max(a, floor)); // data: bins under the floor sit on it
    const families = spec.families || [];
    const rugTop = bottom + 8, RUG_H = 18, rugBottom = rugTop + families.length * RUG_H;
    const H = rugBottom + 46;
    svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    svg.dataset.members = families.map((f) => f.member).join(" ");
    svg.dataset.attributed = report.attributions.map((a) => a.source).join(" ");

    const shaft = spec.reference_shaft || report.record.reference_shaft || "carrier";
    const title = svgNode("title", { id: "spectrum-title" }, svg);
    title.textContent = `Order spectrum of ${report.record.source || "the record"}`;
    const desc = svgNode("desc", { id: "spectrum-desc" }, svg);
    desc.textContent = `Orders ${x0.toFixed(1)} to ${x1.toFixed(1)} of the ${shaft}, amplitude on a log scale ` +
      `from 1e${dLo} to 1e${dHi} m/s². Families: ` + families.map((f) =>
      `${f.member} (${f.lines.length} lines${f.detected ? ", detected" : ""})`).join(", ") +
      `. ${labelled} attributed lines labelled; the table below lists them all.`;

    // Axes and grid
    const grid = svgNode("g", { class: "grid", stroke: "#e3e7ed", "stroke-width": 1 }, svg);
    const yAxis = svgNode("g", { class: "y-axis", "text-anchor": "end", fill: "#3a4250" }, svg);
    for (let d = dLo; d <= dHi; d++) {
      const y = Yaxis(10 ** d);
      svgNode("line", { x1: left, x2: left + plotW, y1: y, y2: y }, grid);
      const t = svgNode("text", { x: left - 8, y: y + 4 }, yAxis);
      t.append("10");
      const sup = svgNode("tspan", { dy: -6, "font-size": 9 }, t);
      sup.textContent = d < 0 ? `\u2212${-d}` : String(d);
      for (let m = 2; m < 10 && d < dHi; m++) {
        const ym = Yaxis(m * 10 ** d);
        svgNode("line", { x1: left - 3, x2: left, y1: ym, y2: ym, stroke: "#3a4250" }, yAxis);
      }
    }
    const yTitle = svgNode("text", { transform: `translate(16 ${top + plotH / 2}) rotate(-90)`, "text-anchor": "middle",
      fill: "#1d2430" }, svg);
    yTitle.textContent = `amplitude (m/s², ${spec.amplitude_kind || "peak"})`;

    const step = niceStep((x1 - x0) / 10);
    const xAxis = svgNode("g", { class: "x-axis", "text-anchor": "middle", fill: "#3a4250" }, svg);
    for (let o = Math.ceil(x0 / step) * step; o <= x1 + 1e-9; o += step) {
      const x = X(o);
      svgNode("line", { x1: x, x2: x, y1: top, y2: bottom }, grid);
      svgNode("line", { x1: x, x2: x, y1: rugBottom, y2: rugBottom + 5, stroke: "#3a4250" }, xAxis);
      svgNode("text", { x, y: rugBottom + 18 }, xAxis).textContent = String(+o.toFixed(6));
    }
    svgNode("line", { x1: left, x2: left + plotW, y1: rugBottom, y2: rugBottom, stroke: "#3a4250" }, xAxis);
    const xTitle = svgNode("text", { x: left + plotW / 2, y: rugBottom + 38, "text-anchor": "middle", fill: "#1d2430" }, svg);
    xTitle.textContent = `order of the ${shaft} (mesh order H_m = ${+spec.mesh_order.toFixed(3)})`;
    svgNode("rect", { x: left, y: top, width: plotW, height: plotH, fill: "none", stroke: "#3a4250" }, svg);

    // Mesh order
    const xm = X(spec.mesh_order);
    svgNode("line", { x1: xm, x2: xm, y1: top, y2: bottom, stroke: "#6b7280", "stroke-dasharray": "4 3" }, svg);
    svgNode("text", { x: xm + 4, y: bottom - 6, fill: "#545e6d", "font-size": 12, class: "halo" }, svg).textContent = "H_m";

    // The spectrum trace
    let d = "";
    for (let i = 0; i < n; i++) d += `${i ? "L" : "M"}${X(xs[i]).toFixed(1)} ${Y(ys[i]).toFixed(1)}`;
    svgNode("path", { d, fill: "none", stroke: "#3a4250", "stroke-width": 0.9, "stroke-linejoin": "round", class: "trace" }, svg);

    // Each family's candidate lines, one row per member under the plot (long ticks n = 1, short n >= 2).
    const evidenceOrders = new Set(report.attributions.flatMap((a) => a.evidence.map((e) => e.order.toFixed(3))));
    families.forEach((f, i) => {
      const y = rugTop + i * RUG_H;
      const g = svgNode("g", { class: "family", "data-member": f.member, "data-lines": f.lines.length,
        "data-detected": f.detected, stroke: COLOUR[f.member] }, svg);
      svgNode("text", { x: left - 8, y: y + 12, "text-anchor": "end", fill: COLOUR[f.member], stroke: "none",
        "font-weight": 600 }, g).textContent = f.member;
      g.dataset.status = memberStatus(report, f.member).key;
      if (!f.lines.length) {
        svgNode("text", { x: left + 6, y: y + 13, fill: "#545e6d", stroke: "none", "font-size": 12 }, g).textContent =
          `no ${f.member} line off the healthy grid in this band: ${memberStatus(report, f.member).words}`;
        return;
      }
      for (const line of f.lines) {
        const x = X(line.order);
        const strong = evidenceOrders.has(line.order.toFixed(3));
        const tick = svgNode("line", { x1: x, x2: x, y1: y + (line.n === 1 ? 2 : 8), y2: y + 15,
          "stroke-width": strong ? 2.6 : 1.2, class: strong ? "line evidence" : "line" }, g);
        svgNode("title", {}, tick).textContent = `${f.member}: ${line.label} at ${line.order.toFixed(3)}` +
          (line.amplitude == null ? "" : `, ${sig(line.amplitude)} m/s²`) +
          (line.snr_db == null ? "" : `, SNR ${line.snr_db.toFixed(1)} dB`) + (line.shared ? " (shared with another member)" : "");
      }
    });

    // The attributed lines: a marker on the peak, a label in one row above the plot, and a leader
    // that drops from the label, fans out between the label row and the plot (labels and lines in
    // the same order, so leaders never cross) and falls straight down onto its peak.
    const calloutLayer = svgNode("g", { class: "callouts" }, svg);
    for (const c of placed) {
      const g = svgNode("g", { class: "callout", "data-order": c.order.toFixed(3), "data-family": c.family,
        "data-member": c.member }, calloutLayer);
      // On the drawn trace (the highest bin within 3 of the line): a baseline change's amplitude
      // is the change, not the line's height, and the marker must sit on what is drawn.
      const px = X(c.order), py = Y(localPeak(xs, ys, c.order, 3));
      svgNode("path", { d: `M${c.lx.toFixed(1)} ${labelBottom}v4L${px.toFixed(1)} ${top}V${(py - 5).toFixed(1)}`,
        fill: "none", stroke: COLOUR[c.member], "stroke-width": 0.9, opacity: 0.85 }, g);
      svgNode("circle", { cx: px, cy: py, r: 4, fill: "#fff", stroke: COLOUR[c.member], "stroke-width": 1.8 }, g);
      svgNode("rect", { x: c.lx - c.w / 2, y: labelTop, width: c.w, height: LABEL_H, rx: 3, fill: "#fff",
        stroke: COLOUR[c.member], "stroke-width": 0.6, class: "label-box" }, g);
      svgNode("text", { x: c.lx, y: labelTop + 14, "text-anchor": "middle", fill: COLOUR[c.member],
        "font-weight": 600, "font-size": LABEL_FONT }, g).textContent = c.top;
      if (!compact) {
        svgNode("text", { x: c.lx, y: labelTop + 28, "text-anchor": "middle", fill: "#1d2430", "font-size": LABEL_FONT }, g)
          .textContent = c.family;
      } else {
        svgNode("title", {}, g).textContent = `${c.top}: ${c.family}`;
      }
    }

    // Reading a bin under the pointer
    const cursor = svgNode("line", { y1: top, y2: bottom, stroke: "#1648b8", "stroke-width": 0.8, visibility: "hidden" }, svg);
    const hit = svgNode("rect", { x: left, y: top, width: plotW, height: plotH, fill: "transparent" }, svg);
    const allLines = families.flatMap((f) => f.lines.map((l) => ({ ...l, member: f.member })));
    hit.addEventListener("mousemove", (ev) => {
      const p = svg.createSVGPoint();
      p.x = ev.clientX; p.y = ev.clientY;
      const u = p.matrixTransform(svg.getScreenCTM().inverse());
      const i = nearest(xs, x0 + ((u.x - left) / plotW) * (x1 - x0));
      cursor.setAttribute("x1", X(xs[i])); cursor.setAttribute("x2", X(xs[i]));
      cursor.setAttribute("visibility", "visible");
      const near = allLines.filter((l) => Math.abs(l.order - xs[i]) < 0.05).map((l) => `${l.member} ${l.label}`);
      $("readout").textContent = `order ${xs[i].toFixed(3)}: ${sig(ys[i])} m/s²` + (near.length ? ` (${near.join(", ")})` : "");
    });
    hit.addEventListener("mouseleave", () => cursor.setAttribute("visibility", "hidden"));

    legend(report, spec, labelled, omitted + callouts.length - labelled, compact);
    svg.dataset.drawn = "true";
  }

  // Labels in one row above the plot, in the order of their lines, spread so that none overlaps:
  // clusters of touching labels are merged and centred on their lines (the least total shift),
  // clamped to the plot's width. Labels show order and family when they fit, else the order only
  // (the family in a tooltip and the table); past that the weakest lines go unlabelled.
  function layoutCallouts(items, lo, hi, gap = 6) {
    const byOrder = [...items].sort((a, b) => a.order - b.order);
    const total = (list, key) => list.reduce((s, c) => s + c[key], 0) + gap * Math.max(0, list.length - 1);
    const compact = total(byOrder, "full") > hi - lo;
    for (const c of byOrder) c.w = compact ? c.compact : c.full;
    while (total(byOrder, "w") > hi - lo) {
      byOrder.splice(byOrder.indexOf(byOrder.reduce((m, c) => (c.snr_db < m.snr_db ? c : m))), 1);
    }
    const clusters = [];
    for (const c of byOrder) {
      clusters.push({ items: [c], start: c.x - c.w / 2, width: c.w });
      for (;;) {
        const cur = clusters[clusters.length - 1];
        cur.start = Math.min(Math.max(cur.start, lo), hi - cur.width);
        const prev = clusters[clusters.length - 2];
        if (!prev || prev.start + prev.width + gap <= cur.start) break;
        clusters.pop();
        const merged = { items: [...prev.items, ...cur.items], width: prev.width + gap + cur.width };
        let offset = 0, sum = 0;
        for (const m of merged.items) { sum += m.x - m.w / 2 - offset; offset += m.w + gap; }
        merged.start = sum / merged.items.length;
        clusters[clusters.length - 1] = merged;
      }
    }
    for (const cl of clusters) {
      let x = cl.start;
      for (const c of cl.items) { c.lx = x + c.w / 2; x += c.w + gap; }
    }
    return { placed: byOrder, compact };
  }

  function legend(report, spec, labelled, omitted, compact) {
    const items = [
      node("li", {}, node("span", { class: "swatch trace" }),
        node("span", { class: "text" }, `order spectrum (${capital(spec.window || "hann")} window, ${spec.amplitude_kind || "peak"} amplitude)`)),
      node("li", {}, node("span", { class: "swatch dashed" }), node("span", { class: "text" }, "mesh order H_m")),
    ];
    for (const f of spec.families || []) {
      const sym = SYMBOL[f.member] || f.member[0];
      const state = memberStatus(report, f.member);
      items.push(node("li", { "data-member": f.member, "data-status": state.key, class: `m-${f.member}` }, node("span", { class: "swatch" }),
        node("span", { class: "text" }, `${f.member} family H_m ± n·H_${sym}/c + k (H_${sym}/c = ${fixed(f.order, 3)}): ` +
          `${f.lines.length} lines, ${state.words}`)));
    }
    if (labelled + omitted) {
      items.push(node("li", {}, node("span", { class: "swatch dot" }), node("span", { class: "text" },
        `attributed line: ${compact ? "order labelled, family on hover and in the table" : "order and family labelled"}` +
        ` (${labelled}` + (omitted ? `, ${omitted} more in the table` : "") + ")")));
    }
    $("legend").replaceChildren(...items);
  }

  function capital(word) { return word.charAt(0).toUpperCase() + word.slice(1); }

  function niceStep(raw) {
    const p = 10 ** Math.floor(Math.log10(raw));
    const f = raw / p;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
  }

  function localPeak(xs, ys, order, halfWidth) {
    const i = nearest(xs, order);
    let peak = ys[i];
    for (let j = Math.max(0, i - halfWidth); j <= Math.min(ys.length - 1, i + halfWidth); j++) peak = Math.max(peak, ys[j]);
    return peak;
  }

  function nearest(xs, x) {
    let lo = 0, hi = xs.length - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (xs[mid] < x) lo = mid; else hi = mid; }
    return x - xs[lo] < xs[hi] - x ? lo : hi;
  }

  // -- DOM helpers -----------------------------------------------------------------------------

  function node(tag, attrs = {}, ...children) {
    const el = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
    el.append(...children);
    return el;
  }

  function svgNode(tag, attrs = {}, parent = null) {
    const el = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
    if (parent) parent.append(el);
    return el;
  }

  function row(cell, values, numeric = []) {
    return node("tr", {}, ...values.map((v, i) => node(cell, numeric[i] ? { class: "num" } : {}, v)));
  }
})();
